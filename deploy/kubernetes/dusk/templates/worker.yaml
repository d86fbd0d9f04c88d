{{- if .Values.worker.enabled }}
{{- $w := .Values.worker }}
{{- $name := include "dusk.worker.fullname" . }}
{{- $selector := include "dusk.selectorLabels" (dict "root" . "component" "worker") }}
{{- $threads := int $w.threads }}
{{- $cacheMiB := add (int $w.cacheLimitMiB) (int $w.cacheHeadroomMiB) }}
{{- if $w.serviceAccount.create }}
apiVersion: v1
kind: ServiceAccount
metadata:
  name: {{ include "dusk.serviceAccountName" (dict "sa" $w.serviceAccount "default" $name) }}
  labels:
    {{- include "dusk.labels" . | nindent 4 }}
    app.kubernetes.io/component: worker
  {{- with $w.serviceAccount.annotations }}
  annotations:
    {{- toYaml . | nindent 4 }}
  {{- end }}
automountServiceAccountToken: false
---
{{- end }}
apiVersion: apps/v1
kind: Deployment
metadata:
  name: {{ $name }}
  labels:
    {{- include "dusk.labels" . | nindent 4 }}
    app.kubernetes.io/component: worker
spec:
  {{- if not .Values.autoscaling.enabled }}
  replicas: {{ $w.replicas }}
  {{- else }}
  # No replicas field: KEDA's HPA owns the count, and an upgrade leaves it.
  {{- end }}
  # A rollout stops old workers with SIGTERM: each finishes its tile first.
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxSurge: 25%
      maxUnavailable: 25%
  selector:
    matchLabels:
      {{- $selector | nindent 6 }}
  template:
    metadata:
      labels:
        {{- $selector | nindent 8 }}
        {{- include "dusk.podLabels" . | nindent 8 }}
        {{- with $w.podLabels }}
        {{- toYaml . | nindent 8 }}
        {{- end }}
      {{- with $w.podAnnotations }}
      annotations:
        {{- toYaml . | nindent 8 }}
      {{- end }}
    spec:
      serviceAccountName: {{ include "dusk.serviceAccountName" (dict "sa" $w.serviceAccount "default" $name) }}
      automountServiceAccountToken: false
      # SIGTERM: the worker finishes and uploads the tile in hand, then
      # exits 0; this must outlast the longest tile (values.yaml).
      terminationGracePeriodSeconds: {{ $w.terminationGracePeriodSeconds }}
      {{- with .Values.imagePullSecrets }}
      imagePullSecrets:
        {{- toYaml . | nindent 8 }}
      {{- end }}
      securityContext:
        {{- toYaml .Values.podSecurityContext | nindent 8 }}
      containers:
        - name: worker
          image: {{ include "dusk.image" . }}
          imagePullPolicy: {{ .Values.image.pullPolicy }}
          # The worker is PID 1 and gets SIGTERM itself (no shell between).
          command: ["dusk-worker"]
          args:
            - --coordinator
            - {{ include "dusk.worker.coordinators" . }}
            - --token-file
            - /etc/dusk/tokens/worker-token
            - --threads
            - {{ $threads | quote }}
            - --name
            - $(POD_NAME)
            - --cache
            - /var/cache/dusk/assets
            - --cache-limit-mib
            - {{ $w.cacheLimitMiB | quote }}
            {{- with $w.extraArgs }}
            {{- toYaml . | nindent 12 }}
            {{- end }}
          env:
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
            {{- if $w.logLevel }}
            - name: RUST_LOG
              value: {{ $w.logLevel | quote }}
            {{- end }}
            {{- with $w.extraEnv }}
            {{- toYaml . | nindent 12 }}
            {{- end }}
          # Derived from --threads: a CPU per render thread, requests equal
          # to limits (Guaranteed QoS).
          resources:
            requests:
              cpu: {{ $threads | quote }}
              memory: {{ $w.memory }}
              ephemeral-storage: {{ printf "%dMi" $cacheMiB }}
            limits:
              cpu: {{ $threads | quote }}
              memory: {{ $w.memory }}
          securityContext:
            {{- toYaml .Values.securityContext | nindent 12 }}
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
            sizeLimit: {{ printf "%dMi" $cacheMiB }}
        - name: tmp
          emptyDir:
            sizeLimit: 64Mi
        # The worker token only: workers never see the client token.
        - name: token
          secret:
            secretName: {{ include "dusk.tokens.secret" . }}
            defaultMode: 0440
            items:
              - key: {{ include "dusk.tokens.workerKey" . }}
                path: worker-token
      {{- with $w.nodeSelector }}
      nodeSelector:
        {{- toYaml . | nindent 8 }}
      {{- end }}
      {{- with $w.tolerations }}
      tolerations:
        {{- toYaml . | nindent 8 }}
      {{- end }}
      {{- with $w.affinity }}
      affinity:
        {{- toYaml . | nindent 8 }}
      {{- end }}
      {{- with $w.topologySpreadConstraints }}
      topologySpreadConstraints:
        {{- toYaml . | nindent 8 }}
      {{- end }}
{{- if $w.podDisruptionBudget.enabled }}
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: {{ $name }}
  labels:
    {{- include "dusk.labels" . | nindent 4 }}
    app.kubernetes.io/component: worker
spec:
  maxUnavailable: {{ $w.podDisruptionBudget.maxUnavailable }}
  selector:
    matchLabels:
      {{- $selector | nindent 6 }}
{{- end }}
{{- end }}
