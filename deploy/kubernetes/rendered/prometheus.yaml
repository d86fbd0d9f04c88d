---
# Source: dusk/templates/coordinator.yaml
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: farm-dusk-coordinator
  labels:
    helm.sh/chart: dusk-0.1.0
    app.kubernetes.io/name: dusk
    app.kubernetes.io/instance: farm
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/managed-by: Helm
    app.kubernetes.io/part-of: dusk
    app.kubernetes.io/component: coordinator
spec:
  minAvailable: 1
  selector:
    matchLabels:
      app.kubernetes.io/name: dusk
      app.kubernetes.io/instance: farm
      app.kubernetes.io/component: coordinator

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
# Source: dusk/templates/coordinator.yaml
apiVersion: v1
kind: ServiceAccount
metadata:
  name: farm-dusk-coordinator
  labels:
    helm.sh/chart: dusk-0.1.0
    app.kubernetes.io/name: dusk
    app.kubernetes.io/instance: farm
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/managed-by: Helm
    app.kubernetes.io/part-of: dusk
    app.kubernetes.io/component: coordinator
automountServiceAccountToken: false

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
# Source: dusk/templates/coordinator.yaml
apiVersion: v1
kind: Service
metadata:
  name: farm-dusk-coordinator
  labels:
    helm.sh/chart: dusk-0.1.0
    app.kubernetes.io/name: dusk
    app.kubernetes.io/instance: farm
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/managed-by: Helm
    app.kubernetes.io/part-of: dusk
    app.kubernetes.io/component: coordinator
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: dusk
    app.kubernetes.io/instance: farm
    app.kubernetes.io/component: coordinator
  ports:
    - name: http
      port: 8470
      targetPort: http
      protocol: TCP

---
# Source: dusk/templates/coordinator.yaml
apiVersion: apps/v1
kind: Deployment
metadata:
  name: farm-dusk-coordinator
  labels:
    helm.sh/chart: dusk-0.1.0
    app.kubernetes.io/name: dusk
    app.kubernetes.io/instance: farm
    app.kubernetes.io/version: "0.1.0"
    app.kubernetes.io/managed-by: Helm
    app.kubernetes.io/part-of: dusk
    app.kubernetes.io/component: coordinator
spec:
  replicas: 2
  # One new replica up and ready before an old one goes: the Service always
  # has a ready replica (migrations are additive, so old and new replicas
  # run side by side; deploy/README.md, "Upgrading").
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxSurge: 1
      maxUnavailable: 0
  selector:
    matchLabels:
      app.kubernetes.io/name: dusk
      app.kubernetes.io/instance: farm
      app.kubernetes.io/component: coordinator
  template:
    metadata:
      labels:
        app.kubernetes.io/name: dusk
        app.kubernetes.io/instance: farm
        app.kubernetes.io/component: coordinator
        app.kubernetes.io/version: "0.1.0"
        app.kubernetes.io/part-of: dusk
    spec:
      serviceAccountName: farm-dusk-coordinator
      automountServiceAccountToken: false
      terminationGracePeriodSeconds: 60
      securityContext:
        fsGroup: 10001
        runAsGroup: 10001
        runAsNonRoot: true
        runAsUser: 10001
        seccompProfile:
          type: RuntimeDefault
      containers:
        - name: coordinator
          image: registry.example.com/render/dusk:0.1.0
          imagePullPolicy: IfNotPresent
          command: ["dusk-coordinator"]
          args:
            - --data
            - /var/lib/dusk
            - --listen
            - 0.0.0.0:8470
            - --replica
            - $(POD_NAME)
            - --database-pool
            - "16"
            - --lease-seconds
            - "30"
            - --client-token-file
            - /etc/dusk/tokens/client-token
            - --worker-token-file
            - /etc/dusk/tokens/worker-token
          env:
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
            # The URL holds the password: from a Secret, never in args.
            - name: DUSK_DATABASE
              valueFrom:
                secretKeyRef:
                  name: dusk-database
                  key: url
            - name: DUSK_OBJECTS
              value: "s3://dusk/farm"
            - name: AWS_REGION
              value: "us-east-1"
            - name: AWS_ACCESS_KEY_ID
              valueFrom:
                secretKeyRef:
                  name: dusk-s3
                  key: access-key-id
            - name: AWS_SECRET_ACCESS_KEY
              valueFrom:
                secretKeyRef:
                  name: dusk-s3
                  key: secret-access-key
          ports:
            - name: http
              containerPort: 8470
              protocol: TCP
          startupProbe:
            httpGet:
              path: /v1/health
              port: http
            failureThreshold: 60
            periodSeconds: 5
            timeoutSeconds: 3
          livenessProbe:
            httpGet:
              path: /v1/health
              port: http
            failureThreshold: 6
            periodSeconds: 10
            timeoutSeconds: 3
          readinessProbe:
            httpGet:
              path: /v1/ready
              port: http
            failureThreshold: 2
            periodSeconds: 5
            timeoutSeconds: 5
          resources:
            limits:
              memory: 2Gi
            requests:
              cpu: 250m
              memory: 512Mi
          securityContext:
            allowPrivilegeEscalation: false
            capabilities:
              drop:
              - ALL
            readOnlyRootFilesystem: true
          volumeMounts:
            - name: data
              mountPath: /var/lib/dusk
            - name: tmp
              mountPath: /tmp
            - name: tokens
              mountPath: /etc/dusk/tokens
              readOnly: true
      volumes:
        # --data keeps only the replica's address and small files: the
        # farm's state is in PostgreSQL and the bucket.
        - name: data
          emptyDir:
            sizeLimit: 256Mi
        - name: tmp
          emptyDir:
            sizeLimit: 64Mi
        - name: tokens
          secret:
            secretName: dusk-tokens
            defaultMode: 0440
            items:
              - key: client-token
                path: client-token
              - key: worker-token
                path: worker-token
      affinity:
        # Replicas on different nodes where the cluster allows it.
        podAntiAffinity:
          preferredDuringSchedulingIgnoredDuringExecution:
            - weight: 100
              podAffinityTerm:
                topologyKey: kubernetes.io/hostname
                labelSelector:
                  matchLabels:
                    app.kubernetes.io/name: dusk
                    app.kubernetes.io/instance: farm
                    app.kubernetes.io/component: coordinator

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
          image: registry.example.com/render/dusk:0.1.0
          imagePullPolicy: IfNotPresent
          # The worker is PID 1 and gets SIGTERM itself (no shell between).
          command: ["dusk-worker"]
          args:
            - --coordinator
            - http://farm-dusk-coordinator:8470
            - --token-file
            - /etc/dusk/tokens/worker-token
            - --threads
            - "2"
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
              cpu: "2"
              memory: 2Gi
              ephemeral-storage: 5120Mi
            limits:
              cpu: "2"
              memory: 2Gi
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
  maxReplicaCount: 20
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
    - type: prometheus
      name: outstanding-tasks
      metadata:
        serverAddress: "http://prometheus-operated.monitoring.svc.cluster.local:9090"
        query: "max(dusk_queue_depth) + (max(dusk_tasks{state=\"leased\"}) or vector(0))"
        threshold: "1"
        activationThreshold: "0"
