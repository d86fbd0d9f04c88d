{{- include "dusk.validate" . }}
{{- /*
Secrets made from values, each only when its group names no existingSecret.
The values are required then: the chart never invents a token or a password
(a render must be reproducible, and a new random token on every upgrade
would lock every worker and client out).
*/}}
{{- if not .Values.tokens.existingSecret }}
apiVersion: v1
kind: Secret
metadata:
  name: {{ include "dusk.tokens.secret" . }}
  labels:
    {{- include "dusk.labels" . | nindent 4 }}
type: Opaque
stringData:
  client-token: {{ required "tokens.client is needed when tokens.existingSecret is empty" .Values.tokens.client | quote }}
  worker-token: {{ required "tokens.worker is needed when tokens.existingSecret is empty" .Values.tokens.worker | quote }}
{{- end }}
{{- if and (include "dusk.database.needed" .) (not .Values.database.existingSecret) }}
---
apiVersion: v1
kind: Secret
metadata:
  name: {{ include "dusk.database.secret" . }}
  labels:
    {{- include "dusk.labels" . | nindent 4 }}
type: Opaque
stringData:
  url: {{ required "database.url is needed when database.existingSecret is empty" .Values.database.url | quote }}
{{- end }}
{{- if and .Values.coordinator.enabled (not .Values.objects.existingSecret) }}
---
apiVersion: v1
kind: Secret
metadata:
  name: {{ include "dusk.objects.secret" . }}
  labels:
    {{- include "dusk.labels" . | nindent 4 }}
type: Opaque
stringData:
  access-key-id: {{ required "objects.accessKeyId is needed when objects.existingSecret is empty" .Values.objects.accessKeyId | quote }}
  secret-access-key: {{ required "objects.secretAccessKey is needed when objects.existingSecret is empty" .Values.objects.secretAccessKey | quote }}
{{- end }}
