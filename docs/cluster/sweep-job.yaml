# A parameter sweep as a Kubernetes Indexed Job: pod i solves the points with
# index % 8 == i and writes its shard to the shared volume; merge them with
#   otoc sweep-merge --sweep /data/sweep.json /data/shard-*.jsonl > table.jsonl
# Put sweep.json on the volume first (e.g. kubectl cp into a pod that mounts it).
apiVersion: batch/v1
kind: Job
metadata:
  name: otoc-sweep
spec:
  completionMode: Indexed
  completions: 8        # the N of --shard I/N
  parallelism: 8
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      securityContext:
        fsGroup: 10001  # the image's otoc user may write the shards
      containers:
        - name: sweep
          image: otoc:latest
          command: ["bash", "-c"]
          args:
            - >-
              otoc sweep /data/sweep.json --threads 2
              --shard "$JOB_COMPLETION_INDEX/8"
              > "/data/shard-$JOB_COMPLETION_INDEX.jsonl"
          resources:
            requests: {cpu: "2", memory: 512Mi}
            limits: {cpu: "2", memory: 1Gi}
          volumeMounts:
            - {name: data, mountPath: /data}
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: otoc-sweep-data
