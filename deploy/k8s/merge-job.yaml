# Merges the shards of shards-job.yaml into /sweep (summary.json, the CSVs, report.html — the
# files of the one-process run — and timing.json). Apply it once job/notereach-shards is complete
# (`kubectl wait --for=condition=complete job/notereach-shards`); if a shard dir is missing or
# duplicated the merge says which and exits 2 (the Job then fails).
apiVersion: batch/v1
kind: Job
metadata:
  name: notereach-merge
  labels:
    app.kubernetes.io/name: notereach
    app.kubernetes.io/component: sweep-merge
spec:
  completions: 1
  parallelism: 1
  backoffLimit: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: notereach
        app.kubernetes.io/component: sweep-merge
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: notereach:latest
          imagePullPolicy: IfNotPresent
          command: ["notereach"]
          args:
            - experiment
            - merge
            - /sweep
            - /sweep/shards/0
            - /sweep/shards/1
            - /sweep/shards/2
            - /sweep/shards/3
          resources:
            requests:
              cpu: "1"
              memory: 512Mi
          volumeMounts:
            - name: sweep
              mountPath: /sweep
      volumes:
        - name: sweep
          persistentVolumeClaim:
            claimName: notereach-sweep
