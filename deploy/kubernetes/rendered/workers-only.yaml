---
# Source: dusk/templates/worker.yaml
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: farm-dusk-worker
  labels:
    helm.sh/chart: dusk-0.1.0
    app.kubernetes.io/name: dusk
    app.kubernetes.io/instance: farm
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/managed-by: Helm
    app.kubernetes.io/part-of: dusk
    app.kubernetes.io/component: worker
spec:
  maxUnavailable: 50%
  selector:
    matchLabels:
      app.kubernetes.io/name: dusk
      app.kubernetes.io/instance: farm
      app.kubernetes.io/component: worker

---
# Source: dusk/templates/worker.yaml
apiVersion: v1
kind: ServiceAccount
metadata:
  name: farm-dusk-worker
  labels:
    helm.sh/chart: dusk-0.1.0
    app.kubernetes.io/name: dusk
    app.kubernetes.io/instance: farm
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/managed-by: Helm
    app.kubernetes.io/part-of: dusk
    app.kubernetes.io/component: worker
automountServiceAccountToken: false

---
# Source: dusk/templates/worker.yaml
apiVersion: apps/v1
kind: Deployment
metadata:
  name: farm-dusk-worker
  labels:
    helm.sh/chart: dusk-0.1.0
    app.kubernetes.io/name: dusk
    app.kubernetes.io/instance: farm
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/managed-by: Helm
    app.kubernetes.io/part-of: dusk
    app.kubernetes.io/component: worker
spec:
  # No replicas field: KEDA's HPA owns the count, and an upgrade leaves it.
  # A rollout stops old workers with SIGTERM: each finishes its tile first.
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxSurge: 25%
      maxUnavailable: 25%
  selector:
    matchLabels:
      app.kubernetes.io/name: dusk
      app.kubernetes.io/instance: farm
      app.kubernetes.io/component: worker
  template:
    metadata:
      labels:
        app.kubernetes.io/name: dusk
        app.kubernetes.io/instance: farm
        app.kubernetes.io/component: worker
        app.kubernetes.io/version: "0.1.0"
        app.kubernetes.io/part-of: dusk
    spec:
      serviceAccountName: farm-dusk-worker
      automountServiceAccountToken: false
      # SIGTERM: the worker finishes and uploads the tile in hand, then
      # exits 0; this must outlast the longest tile (values.yaml).
      terminationGracePeriodSeconds: 600
      securityContext:
        fsGroup: 10001
        runAsGroup: 10001
        runAsNonRoot: true
        runAsUser: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: worker
          image: registry.example.com/render/dusk:0.0.9
          imagePullPolicy: IfNotPresent
          # The worker is PID 1 and gets SIGTERM itself (no shell between).
          command: ["dusk-worker"]
          args:
            - --coordinator
            - http://farm-dusk-coordinator:8470
            - --token-file
            - /etc/dusk/tokens/worker-token
            - --threads
            - "4"
            - --name
            - $(POD_NAME)
            - --cache
            - /var/cache/dusk/assets
            - --cache-limit-mib
            - "4096"
          env:
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
          # Derived from --threads: a CPU per render thread, requests equal
          # to limits (Guaranteed QoS).
          resources:
            requests:
              cpu: "4"
              memory: 4Gi
              ephemeral-storage: 5120Mi
            limits:
              cpu: "4"
              memory: 4Gi
          securityContext:
            allowPrivilegeEscalation: false
            capabilities:
              drop:
              - ALL
            readOnlyRootFilesystem: true
          volumeMounts:
            - name: cache
              mountPath: /var/cache/dusk
            - name: tmp
              mountPath: /tmp
            - name: token
              mountPath: /etc/dusk/tokens
              readOnly: true
      volumes:
        # The asset cache: --cache-limit-mib plus headroom for the assets in
        # use (past sizeLimit the kubelet would evict the pod).
        - name: cache
          emptyDir:
            sizeLimit: 5120Mi
        - name: tmp
          emptyDir:
            sizeLimit: 64Mi
        # The worker token only: workers never see the client token.
        - name: token
          secret:
            secretName: dusk-tokens
            defaultMode: 0440
            items:
              - key: worker-token
                path: worker-token

---
# Source: dusk/templates/autoscaling.yaml
apiVersion: keda.sh/v1alpha1
kind: ScaledObject
metadata:
  name: farm-dusk-worker
  labels:
    helm.sh/chart: dusk-0.1.0
    app.kubernetes.io/name: dusk
    app.kubernetes.io/instance: farm
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/managed-by: Helm
    app.kubernetes.io/part-of: dusk
    app.kubernetes.io/component: worker
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: farm-dusk-worker
  minReplicaCount: 0
  maxReplicaCount: 8
  pollingInterval: 15
  cooldownPeriod: 300
  advanced:
    # Left as KEDA scaled it when the ScaledObject is deleted.
    restoreToOriginalReplicaCount: false
    horizontalPodAutoscalerConfig:
      name: farm-dusk-worker
      # Workers removed by a scale-down get SIGTERM and finish their tile
      # within terminationGracePeriodSeconds; the window keeps a brief dip
      # in the queue from stopping workers that would be wanted again.
      behavior:
        scaleDown:
          stabilizationWindowSeconds: 300
          selectPolicy: Min
          policies:
            - type: Pods
              value: 2
              periodSeconds: 60
        scaleUp:
          stabilizationWindowSeconds: 0
          selectPolicy: Max
          policies:
            - type: Pods
              value: 4
              periodSeconds: 30
  triggers:
    # Tasks queued or being rendered in runnable jobs, one worker each.
    - type: postgresql
      name: outstanding-tasks
      metadata:
        query: "SELECT COUNT(*) FROM tasks t JOIN jobs j ON j.id = t.job_id WHERE t.state IN ('queued', 'leased') AND j.state IN ('queued', 'running') AND j.build = 'dusk-renderer 0.0.9+5d41402abc4b'"
        targetQueryValue: "1"
        activationTargetQueryValue: "0"
      authenticationRef:
        name: farm-dusk-worker-postgresql

---
# Source: dusk/templates/autoscaling.yaml
apiVersion: keda.sh/v1alpha1
kind: TriggerAuthentication
metadata:
  name: farm-dusk-worker-postgresql
  labels:
    helm.sh/chart: dusk-0.1.0
    app.kubernetes.io/name: dusk
    app.kubernetes.io/instance: farm
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/managed-by: Helm
    app.kubernetes.io/part-of: dusk
    app.kubernetes.io/component: worker
spec:
  # The connection URL, from a Secret (it holds a password).
  secretTargetRef:
    - parameter: connection
      name: dusk-database
      key: url
