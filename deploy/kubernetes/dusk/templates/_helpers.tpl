{{/* Names. */}}
{{- define "dusk.name" -}}
{{- default .Chart.Name .Values.nameOverride | trunc 63 | trimSuffix "-" }}
{{- end }}

{{- define "dusk.fullname" -}}
{{- if .Values.fullnameOverride }}
{{- .Values.fullnameOverride | trunc 40 | trimSuffix "-" }}
{{- else }}
{{- $name := default .Chart.Name .Values.nameOverride }}
{{- if contains $name .Release.Name }}
{{- .Release.Name | trunc 40 | trimSuffix "-" }}
{{- else }}
{{- printf "%s-%s" .Release.Name $name | trunc 40 | trimSuffix "-" }}
{{- end }}
{{- end }}
{{- end }}

{{- define "dusk.coordinator.fullname" -}}
{{- printf "%s-coordinator" (include "dusk.fullname" .) }}
{{- end }}

{{- define "dusk.worker.fullname" -}}
{{- printf "%s-worker" (include "dusk.fullname" .) }}
{{- end }}

{{/* Labels: every object; selectors: the stable subset, per component. */}}
{{- define "dusk.labels" -}}
helm.sh/chart: {{ printf "%s-%s" .Chart.Name .Chart.Version | replace "+" "_" }}
app.kubernetes.io/name: {{ include "dusk.name" . }}
app.kubernetes.io/instance: {{ .Release.Name }}
app.kubernetes.io/version: {{ .Chart.AppVersion | quote }}
app.kubernetes.io/managed-by: {{ .Release.Service }}
app.kubernetes.io/part-of: dusk
{{- with .Values.commonLabels }}
{{ toYaml . }}
{{- end }}
{{- end }}

{{- define "dusk.selectorLabels" -}}
app.kubernetes.io/name: {{ include "dusk.name" .root }}
app.kubernetes.io/instance: {{ .root.Release.Name }}
app.kubernetes.io/component: {{ .component }}
{{- end }}

{{/* Pod template labels besides the selector's: no chart version, so a
chart upgrade that changes nothing in a pod restarts no pod. */}}
{{- define "dusk.podLabels" -}}
app.kubernetes.io/version: {{ .Chart.AppVersion | quote }}
app.kubernetes.io/part-of: dusk
{{- with .Values.commonLabels }}
{{ toYaml . }}
{{- end }}
{{- end }}

{{- define "dusk.image" -}}
{{- $tag := default .Chart.AppVersion .Values.image.tag }}
{{- if .Values.image.digest }}
{{- printf "%s@%s" .Values.image.repository .Values.image.digest }}
{{- else }}
{{- printf "%s:%s" .Values.image.repository $tag }}
{{- end }}
{{- end }}

{{/* Secret names: the one you made, or the one the chart makes. */}}
{{- define "dusk.tokens.secret" -}}
{{- default (printf "%s-tokens" (include "dusk.fullname" .)) .Values.tokens.existingSecret }}
{{- end }}

{{- define "dusk.database.secret" -}}
{{- default (printf "%s-database" (include "dusk.fullname" .)) .Values.database.existingSecret }}
{{- end }}

{{- define "dusk.database.secretKey" -}}
{{- if .Values.database.existingSecret }}{{ .Values.database.existingSecretKey }}{{ else }}url{{ end }}
{{- end }}

{{- define "dusk.objects.secret" -}}
{{- default (printf "%s-s3" (include "dusk.fullname" .)) .Values.objects.existingSecret }}
{{- end }}

{{- define "dusk.tokens.clientKey" -}}
{{- if .Values.tokens.existingSecret }}{{ .Values.tokens.clientTokenKey }}{{ else }}client-token{{ end }}
{{- end }}

{{- define "dusk.tokens.workerKey" -}}
{{- if .Values.tokens.existingSecret }}{{ .Values.tokens.workerTokenKey }}{{ else }}worker-token{{ end }}
{{- end }}

{{- define "dusk.objects.accessKeyIdKey" -}}
{{- if .Values.objects.existingSecret }}{{ .Values.objects.accessKeyIdKey }}{{ else }}access-key-id{{ end }}
{{- end }}

{{- define "dusk.objects.secretAccessKeyKey" -}}
{{- if .Values.objects.existingSecret }}{{ .Values.objects.secretAccessKeyKey }}{{ else }}secret-access-key{{ end }}
{{- end }}

{{/* Whether anything reads the database Secret: coordinators, or KEDA's
postgresql trigger given no Secret of its own. "true" or "". */}}
{{- define "dusk.database.needed" -}}
{{- if .Values.coordinator.enabled }}true
{{- else if and .Values.worker.enabled .Values.autoscaling.enabled (eq .Values.autoscaling.trigger "postgresql") (not .Values.autoscaling.postgresql.existingSecret) }}true
{{- end }}
{{- end }}

{{/* The coordinator's in-cluster URL. */}}
{{- define "dusk.coordinator.url" -}}
{{- printf "http://%s:%v" (include "dusk.coordinator.fullname" .) .Values.coordinator.port }}
{{- end }}

{{/* The URLs workers are given, comma-separated. */}}
{{- define "dusk.worker.coordinators" -}}
{{- if .Values.worker.coordinators }}
{{- join "," .Values.worker.coordinators }}
{{- else if .Values.coordinator.enabled }}
{{- include "dusk.coordinator.url" . }}
{{- else }}
{{- fail "worker.coordinators: give the coordinator URLs when coordinator.enabled is false" }}
{{- end }}
{{- end }}

{{- define "dusk.serviceAccountName" -}}
{{- if .sa.create }}
{{- default .default .sa.name }}
{{- else }}
{{- default "default" .sa.name }}
{{- end }}
{{- end }}

{{/* KEDA's SQL: the query, narrowed to one renderer build if given. */}}
{{- define "dusk.autoscaling.query" -}}
{{- $p := .Values.autoscaling.postgresql }}
{{- $query := $p.query | trim }}
{{- if $p.build }}
{{- $build := printf "'%s'" (replace "'" "''" $p.build) }}
{{- if $p.unstartedJobs }}
{{- printf "%s AND (j.build = %s OR j.build IS NULL)" $query $build }}
{{- else }}
{{- printf "%s AND j.build = %s" $query $build }}
{{- end }}
{{- else }}
{{- $query }}
{{- end }}
{{- end }}

{{/* Checks of values that would otherwise fail only at run time. */}}
{{- define "dusk.validate" -}}
{{- if not (has .Values.autoscaling.trigger (list "postgresql" "metrics-api" "prometheus")) }}
{{- fail (printf "autoscaling.trigger: %q is not one of postgresql, metrics-api, prometheus" .Values.autoscaling.trigger) }}
{{- end }}
{{- if lt (int .Values.worker.threads) 1 }}
{{- fail "worker.threads must be at least 1" }}
{{- end }}
{{- if and .Values.autoscaling.enabled .Values.worker.enabled (eq .Values.autoscaling.trigger "prometheus") (not .Values.autoscaling.prometheus.serverAddress) }}
{{- fail "autoscaling.prometheus.serverAddress is needed with autoscaling.trigger=prometheus" }}
{{- end }}
{{- if and .Values.autoscaling.enabled .Values.worker.enabled (eq .Values.autoscaling.trigger "metrics-api") (not .Values.coordinator.enabled) (not .Values.autoscaling.metricsApi.url) }}
{{- fail "autoscaling.metricsApi.url is needed with autoscaling.trigger=metrics-api when coordinator.enabled is false" }}
{{- end }}
{{- if not (hasPrefix "s3://" .Values.objects.url) }}
{{- fail (printf "objects.url: %q is not s3://BUCKET/PREFIX" .Values.objects.url) }}
{{- end }}
{{- end }}
