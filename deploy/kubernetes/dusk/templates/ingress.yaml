{{- if and .Values.coordinator.enabled .Values.ingress.enabled }}
{{- $i := .Values.ingress }}
apiVersion: networking.k8s.io/v1
kind: Ingress
metadata:
  name: {{ include "dusk.coordinator.fullname" . }}
  labels:
    {{- include "dusk.labels" . | nindent 4 }}
    app.kubernetes.io/component: coordinator
  {{- with $i.annotations }}
  annotations:
    {{- toYaml . | nindent 4 }}
  {{- end }}
spec:
  {{- with $i.className }}
  ingressClassName: {{ . }}
  {{- end }}
  {{- if $i.tlsSecretName }}
  tls:
    - hosts:
        - {{ required "ingress.host is needed with ingress.tlsSecretName" $i.host | quote }}
      secretName: {{ $i.tlsSecretName }}
  {{- end }}
  rules:
    - {{- with $i.host }}
      host: {{ . | quote }}
      {{- end }}
      http:
        paths:
          - path: /
            pathType: Prefix
            backend:
              service:
                name: {{ include "dusk.coordinator.fullname" . }}
                port:
                  name: http
{{- end }}
