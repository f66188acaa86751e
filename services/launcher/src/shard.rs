//! Experiments spread over machines: `tgrasp experiment --shard I/N` runs every Nth trial
//! of the plan (trials I, I + N, I + 2N, ... counting from 1); `merge.rs` joins the shards'
//! folders. A batch scheduler (a Slurm array job, a Kubernetes indexed Job) gives each task
//! its I; see `deploy/`.

/// Shard `index` of `count`, both counted from 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: u32,
    pub count: u32,
}

impl std::str::FromStr for Shard {
    type Err = String;

    /// `I/N` with 1 <= I <= N.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad =
            |why: &str| format!("shard {s:?}: {why}; expected I/N with 1 <= I <= N, e.g. 2/3");
        let (i, n) = s.split_once('/').ok_or_else(|| bad("no '/'"))?;
        let parse = |v: &str, what: &str| {
            v.trim()
                .parse::<u32>()
                .map_err(|_| bad(&format!("{what} {v:?} is not a whole number")))
        };
        let (index, count) = (parse(i, "I")?, parse(n, "N")?);
        if count == 0 || index == 0 || index > count {
            return Err(bad("I must lie in 1..=N"));
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// Whether this shard runs trial number `trial` (numbered from 1 in plan order).
    pub fn takes(&self, trial: u32) -> bool {
        (trial - 1) % self.count == self.index - 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shard_is_i_of_n_and_anything_else_is_refused_naming_it() {
        assert_eq!("2/3".parse(), Ok(Shard { index: 2, count: 3 }));
        assert_eq!(
            "1/1".parse::<Shard>().map(|s| s.to_string()),
            Ok("1/1".into())
        );
        for bad in ["0/3", "4/3", "1/0", "3", "a/3", "1/b", "-1/3", ""] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert!(e.contains(&format!("{bad:?}")), "{bad}: {e}");
        }
    }

    #[test]
    fn the_shards_of_a_split_take_every_trial_once() {
        // 2 objects x 7 pose errors x with/without adjustment.
        let plan: Vec<u32> = (1..=28).collect();
        for count in 1..=5u32 {
            let mut sizes = Vec::new();
            for trial in &plan {
                let takers: Vec<u32> = (1..=count)
                    .filter(|&index| Shard { index, count }.takes(*trial))
                    .collect();
                assert_eq!(takers.len(), 1, "trial {trial} of {count} shards");
                sizes.push(takers[0]);
            }
            // Every Nth: the shards' sizes differ by at most one.
            let per: Vec<usize> = (1..=count)
                .map(|i| sizes.iter().filter(|&&s| s == i).count())
                .collect();
            let (lo, hi) = (per.iter().min().unwrap(), per.iter().max().unwrap());
            assert!(hi - lo <= 1, "{count} shards: {per:?}");
        }
    }
}
