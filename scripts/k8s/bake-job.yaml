# weavelight's catalogue bake as a Kubernetes Indexed Job: one pod per unit of the plan, the
# pod's JOB_COMPLETION_INDEX as the unit. See docs/SLURM.md, "Kubernetes".
#
# Fill in from the plan (scripts/k8s/job.sh PLAN.json IMAGE CLAIM prints this file filled in):
#   UNITS      the plan's "units"           (completions and parallelism)
#   CPUS       the plan's "cpus_per_task"
#   MEM_MB     the plan's "mem_mb"
#   IMAGE      an image with the weavelight binary on PATH (and libembree3 for embree backends)
#   CLAIM      a ReadWriteMany PersistentVolumeClaim holding /data: the catalogue, its weave
#              files, PLAN.json (made inside a pod with the same mount, so that the plan's
#              absolute weave paths hold in every pod) and the output directory.
apiVersion: batch/v1
kind: Job
metadata:
  name: weavelight-bake
spec:
  completionMode: Indexed
  completions: UNITS
  parallelism: UNITS
  # A failed unit is retried on its own (Kubernetes ≥ 1.29); the merge names any that never
  # succeeded.
  backoffLimitPerIndex: 2
  maxFailedIndexes: UNITS
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: unit
          image: IMAGE
          command:
            - sh
            - -c
            - >-
              exec weavelight bake --plan /data/plan.json --unit "$JOB_COMPLETION_INDEX"
              --out /data/out --cache-dir /data/out/f-cache --threads "$WEAVELIGHT_THREADS" --json
          env:
            - name: WEAVELIGHT_THREADS
              valueFrom:
                resourceFieldRef:
                  resource: limits.cpu
          resources:
            requests: { cpu: "CPUS", memory: "MEM_MBMi" }
            limits: { cpu: "CPUS", memory: "MEM_MBMi" }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: CLAIM
---
# The merge: run it once the bake Job is complete
#   kubectl wait --for=condition=complete --timeout=24h job/weavelight-bake
#   kubectl apply -f merge-job.yaml   (the second document of job.sh's output)
# It exits 3 and names the units to run again when some are missing.
apiVersion: batch/v1
kind: Job
metadata:
  name: weavelight-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: IMAGE
          command: ["weavelight", "bake", "--merge", "/data/plan.json", "--out", "/data/out", "--json"]
          resources:
            requests: { cpu: "CPUS", memory: "MEM_MBMi" }
            limits: { cpu: "CPUS", memory: "MEM_MBMi" }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: CLAIM
