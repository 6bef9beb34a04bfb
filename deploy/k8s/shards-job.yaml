# One experiment split into N shards as an Indexed Job: Pod I runs
# `notereach experiment ... --shard I/N --out /sweep/shards/I` (I = JOB_COMPLETION_INDEX).
# N appears three times here (completions, parallelism, the "/4" of --shard) and once more as the
# list of shard dirs in merge-job.yaml; tests/deploy/k8s_manifests_test.py checks they agree.
# Run:  kubectl apply -f deploy/k8s/pvc.yaml -f deploy/k8s/shards-job.yaml
#       kubectl wait --for=condition=complete job/notereach-shards --timeout=6h
#       kubectl apply -f deploy/k8s/merge-job.yaml
apiVersion: batch/v1
kind: Job
metadata:
  name: notereach-shards
  labels:
    app.kubernetes.io/name: notereach
    app.kubernetes.io/component: sweep-shards
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  # A failed shard is retried; its --out dir is rewritten from scratch.
  backoffLimit: 4
  template:
    metadata:
      labels:
        app.kubernetes.io/name: notereach
        app.kubernetes.io/component: sweep-shards
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          # The project's image (`docker build -t notereach .`); push it to a registry the cluster
          # pulls from and put that name here.
          image: notereach:latest
          imagePullPolicy: IfNotPresent
          env:
            # Set by the Job controller for Indexed Jobs; declared here from the Pod's annotation
            # so that $(JOB_COMPLETION_INDEX) below is expanded by the kubelet.
            - name: JOB_COMPLETION_INDEX
              valueFrom:
                fieldRef:
                  fieldPath: metadata.annotations['batch.kubernetes.io/job-completion-index']
            - name: NOTEREACH_PROGRESS
              value: json
          command: ["notereach"]
          args:
            - experiment
            - strategies
            - --runs
            - "30"
            - --jobs
            - "2"
            - --shard
            - $(JOB_COMPLETION_INDEX)/4
            - --out
            - /sweep/shards/$(JOB_COMPLETION_INDEX)
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
          volumeMounts:
            - name: sweep
              mountPath: /sweep
      volumes:
        - name: sweep
          persistentVolumeClaim:
            claimName: notereach-sweep
