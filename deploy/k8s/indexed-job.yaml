# A prox-mc campaign spread over a Kubernetes Indexed Job: the pod with completion index K
# flies shard K of N (N = completions), resuming its own interrupted output after a pod
# restart (a second writer of one shard is refused by its lock). Every pod writes to the
# same ReadWriteMany volume. When the Job completes,
# merge the shards (for example with a second Job running the same image):
#
#   prox-mc merge /results/robustness/shard-*-of-3 --out /results/robustness/merged
#
# Build an image with the prox-mc binary and the campaigns directory; set its name below.
# The default build targets x86-64-v3 (AVX2; README, "Build profile and CI"): on older
# nodes prox-mc exits 4 and says how to rebuild. x86-64-v3 and baseline builds gave the
# same bits on one machine; nodes of different CPU types may differ in rare last bits
# (the system libm, used by the draws and chi(t), is chosen by CPU); merge takes each
# run as its shard flew it.
apiVersion: batch/v1
kind: Job
metadata:
  name: prox-mc-robustness
spec:
  completionMode: Indexed
  completions: 3            # N shards; JOB_COMPLETION_INDEX is 0..N-1
  parallelism: 3
  backoffLimitPerIndex: 3   # a failing shard retries without failing the others
  podReplacementPolicy: Failed   # never two pods of one index at once (one writer per shard)
  podFailurePolicy:
    rules:
      - action: Ignore           # a preemption or eviction does not use up the retries
        onPodConditions:
          - type: DisruptionTarget
            status: "True"       # required by the Job API schema up to 1.34
  template:
    spec:
      restartPolicy: Never
      terminationGracePeriodSeconds: 120   # time for prox-mc to commit after SIGTERM
      containers:
        - name: prox-mc
          image: registry.example.org/prox-mc:latest
          command: ["/bin/sh", "-c"]
          args:
            - |
              n=3
              k="$JOB_COMPLETION_INDEX"
              dir="/results/robustness/shard-$k-of-$n"
              # --resume starts the shard, continues it after a restart, or does nothing
              # if it is complete; prox-mc runs in the background so that this shell
              # (PID 1) passes the pod's SIGTERM on and prox-mc keeps what is complete.
              prox-mc run /campaigns/robustness.yaml --shard "$k/$n" --out "$dir" --quiet --resume &
              pid=$!
              trap 'kill -TERM "$pid" 2>/dev/null' TERM INT
              wait "$pid"; code=$?
              while kill -0 "$pid" 2>/dev/null; do wait "$pid"; code=$?; done
              # 1 = a gate failed on this slice; gates are judged on the merged result
              [ "$code" -eq 0 ] || [ "$code" -eq 1 ] || exit "$code"
          env:
            - name: RAYON_NUM_THREADS
              value: "4"
          resources:
            requests: {cpu: "4", memory: 256Mi}
            limits: {memory: 1Gi}
          volumeMounts:
            - {name: results, mountPath: /results}
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: prox-mc-results
