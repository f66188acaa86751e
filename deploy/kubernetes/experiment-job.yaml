# One experiment split over a Kubernetes indexed Job: pod I (JOB_COMPLETION_INDEX, from 0)
# runs shard I+1 of 4 into /results/shard-I on a shared volume; once the Job completes,
#   kubectl apply -f deploy/kubernetes/experiment-job.yaml
#   kubectl wait --for=condition=complete job/tgrasp-experiment --timeout=4h
# run the merge in any pod with the volume mounted:
#   tgrasp merge --out /results/merged /results/shard-*
# The image holds a release build of this checkout (target/release, configs/, models/) at
# /tactile-grasp and the database at data/experience.rkyv (build it into the image, or onto
# the volume once, with tgrasp-db build): `tgrasp merge` refuses shards whose run.json
# differs, so every pod must run the same build, database and model. For another N, change
# completions, parallelism and SHARDS together.
apiVersion: batch/v1
kind: Job
metadata:
  name: tgrasp-experiment
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  backoffLimit: 8
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: experiment
          image: tactile-grasp:latest
          workingDir: /tactile-grasp
          env:
            - name: SHARDS
              value: "4"
          command: ["/bin/sh", "-c"]
          # A pod restarted after a failure resumes its shard's folder (trials.jsonl).
          args:
            - >-
              exec target/release/tgrasp experiment
              --trials-per-object 100
              --shard "$((JOB_COMPLETION_INDEX + 1))/${SHARDS}"
              --out "/results/shard-${JOB_COMPLETION_INDEX}"
          resources:
            requests: { cpu: "2", memory: 4Gi }
          # iceoryx2's shared memory is the pod's own /dev/shm (the pipeline uses well
          # under a megabyte of it), so pods on one node never share a prefix.
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim: { claimName: tgrasp-results }
