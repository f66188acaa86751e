//! `tgrasp-db shapes`: writes shapes of the library (`shapes`) as OBJ files, one per shape,
//! with a JSON index of their parameters, masses and frictions.

use anyhow::{Context, Result};
use clap::Args;
use serde::Serialize;
use shapes::Family;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ShapesArgs {
    /// The family: superquadric, frustum, cone, torus, convex_hull, mug, box_lid, box_stem or
    /// bottle.
    #[arg(long, value_parser = parse_family)]
    pub family: Family,
    /// How many shapes.
    #[arg(long, default_value_t = 10)]
    pub count: usize,
    /// The seed: the same shapes for the same seed, on any machine.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The folder the OBJ files and shapes.json go to (made if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

fn parse_family(name: &str) -> Result<Family, String> {
    Family::from_name(name).ok_or_else(|| {
        let names: Vec<&str> = Family::ALL.iter().map(|f| f.name()).collect();
        format!("unknown family {name:?}; one of {}", names.join(", "))
    })
}

#[derive(Serialize)]
struct Entry<'a> {
    name: &'a str,
    file: String,
    parameters: Vec<(&'static str, f32)>,
    mass_kg: f32,
    friction: f32,
    volume_mm3: f64,
    triangles: usize,
}

pub fn run(args: &ShapesArgs) -> Result<()> {
    std::fs::create_dir_all(&args.out).with_context(|| format!("making {}", args.out.display()))?;
    let drawn = shapes::draw(args.family, args.count, args.seed);
    let mut index = Vec::with_capacity(drawn.len());
    for s in &drawn {
        let file = format!("{}.obj", s.name);
        let path = args.out.join(&file);
        let header = format!(
            "{}: tactile-grasp shape library (`tgrasp-db shapes`), mm",
            s.name
        );
        std::fs::write(&path, s.mesh.to_obj(&[&header]))
            .with_context(|| format!("writing {}", path.display()))?;
        let names = args.family.ranges().iter().map(|r| r.0);
        index.push(Entry {
            name: &s.name,
            file,
            parameters: names.zip(s.params.values.iter().copied()).collect(),
            mass_kg: s.mass_kg,
            friction: s.friction,
            volume_mm3: s.mesh.volume_mm3(),
            triangles: s.mesh.triangles.len(),
        });
    }
    let json = args.out.join("shapes.json");
    std::fs::write(&json, serde_json::to_string_pretty(&index)?)
        .with_context(|| format!("writing {}", json.display()))?;
    println!(
        "tgrasp-db: wrote {} {} shapes (seed {}) and shapes.json to {}",
        drawn.len(),
        args.family,
        args.seed,
        args.out.display()
    );
    Ok(())
}
