# A sharded `swrc sweep` as a Kubernetes Indexed Job, and `swrc sweep merge` as a second
# Job; every pod mounts the same ReadWriteMany volume at /out. Run and wait with:
#
#   kubectl apply -f examples/cluster/sweep-indexed-job.yaml
#   kubectl wait --for=condition=complete --timeout=24h job/swrc-sweep-merge
#
# Pod K gets JOB_COMPLETION_INDEX = K (0-based); Kubernetes gives no count, so
# SWRC_SHARD_COUNT must equal `completions`. A pod that failed or was evicted is rerun with
# the same index (backoffLimitPerIndex, Kubernetes >= 1.29) and computes only the points
# not yet on the volume. The merge Job starts at once but refuses, and is retried, until
# every point is on disk; to run it strictly after the shards, apply the first two
# documents, `kubectl wait --for=condition=complete job/swrc-sweep`, then the third.
# The image is any image with `swrc` on its PATH.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: swrc-sweep-out
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 1Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: swrc-sweep
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: swrc:latest
          env:
            - name: SWRC_SHARD_COUNT
              value: "16"
          command:
            - swrc
            - sweep
            - --task=mc,ipc
            - --param=theta
            - --values=5e-11,1e-10,2e-10,4e-10,8e-10
            - --param2=alpha
            - --values2=5e-4,5e-3,5e-2
            - --threads=2
            - --out=/out
          resources:
            requests:
              cpu: "2"
          volumeMounts:
            - name: out
              mountPath: /out
      volumes:
        - name: out
          persistentVolumeClaim:
            claimName: swrc-sweep-out
---
# The merge: writes /out/sweep.csv, sweep.json and the PNGs once the grid is complete.
apiVersion: batch/v1
kind: Job
metadata:
  name: swrc-sweep-merge
spec:
  # About 3 hours of retries (the delay doubles up to 6 minutes): raise for longer sweeps.
  backoffLimit: 30
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: swrc:latest
          command: [swrc, sweep, merge, /out]
          volumeMounts:
            - name: out
              mountPath: /out
      volumes:
        - name: out
          persistentVolumeClaim:
            claimName: swrc-sweep-out
