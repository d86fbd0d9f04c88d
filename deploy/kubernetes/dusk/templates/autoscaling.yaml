{{- if and .Values.worker.enabled .Values.autoscaling.enabled }}
{{- $a := .Values.autoscaling }}
{{- $name := include "dusk.worker.fullname" . }}
{{- $auth := "" }}
{{- if eq $a.trigger "postgresql" }}
{{- $auth = printf "%s-postgresql" $name }}
apiVersion: keda.sh/v1alpha1
kind: TriggerAuthentication
metadata:
  name: {{ $auth }}
  labels:
    {{- include "dusk.labels" . | nindent 4 }}
    app.kubernetes.io/component: worker
spec:
  # The connection URL, from a Secret (it holds a password).
  secretTargetRef:
    - parameter: connection
      {{- if $a.postgresql.existingSecret }}
      name: {{ $a.postgresql.existingSecret }}
      key: {{ $a.postgresql.existingSecretKey }}
      {{- else }}
      name: {{ include "dusk.database.secret" . }}
      key: {{ include "dusk.database.secretKey" . }}
      {{- end }}
---
{{- else if eq $a.trigger "metrics-api" }}
{{- $auth = printf "%s-metrics" $name }}
apiVersion: keda.sh/v1alpha1
kind: TriggerAuthentication
metadata:
  name: {{ $auth }}
  labels:
    {{- include "dusk.labels" . | nindent 4 }}
    app.kubernetes.io/component: worker
spec:
  # GET /metrics takes the worker token (it cannot submit or read frames).
  secretTargetRef:
    - parameter: token
      name: {{ include "dusk.tokens.secret" . }}
      key: {{ include "dusk.tokens.workerKey" . }}
---
{{- else if $a.prometheus.authenticationRef }}
{{- $auth = $a.prometheus.authenticationRef }}
{{- end }}
apiVersion: keda.sh/v1alpha1
kind: ScaledObject
metadata:
  name: {{ $name }}
  labels:
    {{- include "dusk.labels" . | nindent 4 }}
    app.kubernetes.io/component: worker
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: Deployment
    name: {{ $name }}
  minReplicaCount: {{ $a.minReplicas }}
  maxReplicaCount: {{ $a.maxReplicas }}
  pollingInterval: {{ $a.pollingInterval }}
  cooldownPeriod: {{ $a.cooldownPeriod }}
  {{- with $a.fallback }}
  fallback:
    {{- toYaml . | nindent 4 }}
  {{- end }}
  advanced:
    # Left as KEDA scaled it when the ScaledObject is deleted.
    restoreToOriginalReplicaCount: false
    horizontalPodAutoscalerConfig:
      name: {{ $name }}
      # Workers removed by a scale-down get SIGTERM and finish their tile
      # within terminationGracePeriodSeconds; the window keeps a brief dip
      # in the queue from stopping workers that would be wanted again.
      behavior:
        scaleDown:
          stabilizationWindowSeconds: {{ $a.scaleDown.stabilizationWindowSeconds }}
          selectPolicy: Min
          policies:
            - type: Pods
              value: {{ $a.scaleDown.pods }}
              periodSeconds: {{ $a.scaleDown.periodSeconds }}
        scaleUp:
          stabilizationWindowSeconds: {{ $a.scaleUp.stabilizationWindowSeconds }}
          selectPolicy: Max
          policies:
            - type: Pods
              value: {{ $a.scaleUp.pods }}
              periodSeconds: {{ $a.scaleUp.periodSeconds }}
  triggers:
    {{- if eq $a.trigger "postgresql" }}
    # Tasks queued or being rendered in runnable jobs, one worker each.
    - type: postgresql
      name: outstanding-tasks
      metadata:
        query: {{ include "dusk.autoscaling.query" . | quote }}
        targetQueryValue: {{ $a.tasksPerWorker | quote }}
        activationTargetQueryValue: {{ $a.activationTasks | quote }}
      authenticationRef:
        name: {{ $auth }}
    {{- else if eq $a.trigger "metrics-api" }}
    # dusk_queue_depth from the coordinator's Prometheus text; every replica
    # reports the same store-wide gauge.
    - type: metrics-api
      name: queue-depth
      metadata:
        url: {{ default (printf "%s/metrics" (include "dusk.coordinator.url" .)) $a.metricsApi.url | quote }}
        format: prometheus
        valueLocation: dusk_queue_depth
        authMode: bearer
        targetValue: {{ $a.tasksPerWorker | quote }}
        activationTargetValue: {{ $a.activationTasks | quote }}
      authenticationRef:
        name: {{ $auth }}
    {{- else }}
    - type: prometheus
      name: outstanding-tasks
      metadata:
        serverAddress: {{ $a.prometheus.serverAddress | quote }}
        query: {{ $a.prometheus.query | quote }}
        threshold: {{ $a.tasksPerWorker | quote }}
        activationThreshold: {{ $a.activationTasks | quote }}
      {{- if $auth }}
      authenticationRef:
        name: {{ $auth }}
      {{- end }}
    {{- end }}
{{- end }}
