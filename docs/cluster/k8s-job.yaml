# Kubernetes indexed Job: 64 shards; pod k runs shard k (JOB_COMPLETION_INDEX).
# Failed pods are retried and resume (complete objects are skipped). kubectl apply -f k8s-job.yaml
apiVersion: batch/v1
kind: Job
metadata:
  name: shapegrasp-data
spec:
  completionMode: Indexed
  completions: 64
  parallelism: 64
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: datagen
          image: registry.example.invalid/shapegrasp:latest
          command: ["/bin/sh", "-c"]
          args:
            - >-
              shapegrasp --threads 8 data make --procedural 57000 --out /data --views 100
              --scale-aug --seed 0 --shard "$JOB_COMPLETION_INDEX" --num-shards 64
          resources:
            requests: { cpu: "8", memory: 16Gi }
            limits: { memory: 16Gi }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: shapegrasp-data }
