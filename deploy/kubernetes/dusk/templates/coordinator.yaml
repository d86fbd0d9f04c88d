{{- if .Values.coordinator.enabled }}
{{- $c := .Values.coordinator }}
{{- $name := include "dusk.coordinator.fullname" . }}
{{- $selector := include "dusk.selectorLabels" (dict "root" . "component" "coordinator") }}
{{- if $c.serviceAccount.create }}
apiVersion: v1
kind: ServiceAccount
metadata:
  name: {{ include "dusk.serviceAccountName" (dict "sa" $c.serviceAccount "default" $name) }}
  labels:
    {{- include "dusk.labels" . | nindent 4 }}
    app.kubernetes.io/component: coordinator
  {{- with $c.serviceAccount.annotations }}
  annotations:
    {{- toYaml . | nindent 4 }}
  {{- end }}
automountServiceAccountToken: false
---
{{- end }}
apiVersion: v1
kind: Service
metadata:
  name: {{ $name }}
  labels:
    {{- include "dusk.labels" . | nindent 4 }}
    app.kubernetes.io/component: coordinator
  {{- with $c.service.annotations }}
  annotations:
    {{- toYaml . | nindent 4 }}
  {{- end }}
spec:
  type: {{ $c.service.type }}
  selector:
    {{- $selector | nindent 4 }}
  ports:
    - name: http
      port: {{ $c.port }}
      targetPort: http
      protocol: TCP
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: {{ $name }}
  labels:
    {{- include "dusk.labels" . | nindent 4 }}
    app.kubernetes.io/component: coordinator
spec:
  replicas: {{ $c.replicas }}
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
      {{- $selector | nindent 6 }}
  template:
    metadata:
      labels:
        {{- $selector | nindent 8 }}
        {{- include "dusk.podLabels" . | nindent 8 }}
        {{- with $c.podLabels }}
        {{- toYaml . | nindent 8 }}
        {{- end }}
      {{- with $c.podAnnotations }}
      annotations:
        {{- toYaml . | nindent 8 }}
      {{- end }}
    spec:
      serviceAccountName: {{ include "dusk.serviceAccountName" (dict "sa" $c.serviceAccount "default" $name) }}
      automountServiceAccountToken: false
      terminationGracePeriodSeconds: {{ $c.terminationGracePeriodSeconds }}
      {{- with .Values.imagePullSecrets }}
      imagePullSecrets:
        {{- toYaml . | nindent 8 }}
      {{- end }}
      securityContext:
        {{- toYaml .Values.podSecurityContext | nindent 8 }}
      containers:
        - name: coordinator
          image: {{ include "dusk.image" . }}
          imagePullPolicy: {{ .Values.image.pullPolicy }}
          command: ["dusk-coordinator"]
          args:
            - --data
            - /var/lib/dusk
            - --listen
            - 0.0.0.0:{{ $c.port }}
            - --replica
            - $(POD_NAME)
            - --database-pool
            - {{ .Values.database.pool | quote }}
            - --lease-seconds
            - {{ $c.leaseSeconds | quote }}
            - --client-token-file
            - /etc/dusk/tokens/client-token
            - --worker-token-file
            - /etc/dusk/tokens/worker-token
            {{- if .Values.objects.endpoint }}
            - --s3-endpoint
            - {{ .Values.objects.endpoint }}
            {{- end }}
            {{- if .Values.objects.allowHttp }}
            - --s3-allow-http
            {{- end }}
            {{- with $c.extraArgs }}
            {{- toYaml . | nindent 12 }}
            {{- end }}
          env:
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
            # The URL holds the password: from a Secret, never in args.
            - name: DUSK_DATABASE
              valueFrom:
                secretKeyRef:
                  name: {{ include "dusk.database.secret" . }}
                  key: {{ include "dusk.database.secretKey" . }}
            - name: DUSK_OBJECTS
              value: {{ .Values.objects.url | quote }}
            - name: AWS_REGION
              value: {{ .Values.objects.region | quote }}
            - name: AWS_ACCESS_KEY_ID
              valueFrom:
                secretKeyRef:
                  name: {{ include "dusk.objects.secret" . }}
                  key: {{ include "dusk.objects.accessKeyIdKey" . }}
            - name: AWS_SECRET_ACCESS_KEY
              valueFrom:
                secretKeyRef:
                  name: {{ include "dusk.objects.secret" . }}
                  key: {{ include "dusk.objects.secretAccessKeyKey" . }}
            {{- if $c.logLevel }}
            - name: RUST_LOG
              value: {{ $c.logLevel | quote }}
            {{- end }}
            {{- with $c.extraEnv }}
            {{- toYaml . | nindent 12 }}
            {{- end }}
          ports:
            - name: http
              containerPort: {{ $c.port }}
              protocol: TCP
          startupProbe:
            httpGet:
              path: /v1/health
              port: http
            {{- toYaml $c.startupProbe | nindent 12 }}
          livenessProbe:
            httpGet:
              path: /v1/health
              port: http
            {{- toYaml $c.livenessProbe | nindent 12 }}
          readinessProbe:
            httpGet:
              path: /v1/ready
              port: http
            {{- toYaml $c.readinessProbe | nindent 12 }}
          resources:
            {{- toYaml $c.resources | nindent 12 }}
          securityContext:
            {{- toYaml .Values.securityContext | nindent 12 }}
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
            sizeLimit: {{ $c.dataSizeLimit }}
        - name: tmp
          emptyDir:
            sizeLimit: 64Mi
        - name: tokens
          secret:
            secretName: {{ include "dusk.tokens.secret" . }}
            defaultMode: 0440
            items:
              - key: {{ include "dusk.tokens.clientKey" . }}
                path: client-token
              - key: {{ include "dusk.tokens.workerKey" . }}
                path: worker-token
      {{- with $c.nodeSelector }}
      nodeSelector:
        {{- toYaml . | nindent 8 }}
      {{- end }}
      {{- with $c.tolerations }}
      tolerations:
        {{- toYaml . | nindent 8 }}
      {{- end }}
      affinity:
        {{- if $c.affinity }}
        {{- toYaml $c.affinity | nindent 8 }}
        {{- else }}
        # Replicas on different nodes where the cluster allows it.
        podAntiAffinity:
          preferredDuringSchedulingIgnoredDuringExecution:
            - weight: 100
              podAffinityTerm:
                topologyKey: kubernetes.io/hostname
                labelSelector:
                  matchLabels:
                    {{- $selector | nindent 20 }}
        {{- end }}
      {{- with $c.topologySpreadConstraints }}
      topologySpreadConstraints:
        {{- toYaml . | nindent 8 }}
      {{- end }}
{{- if and $c.podDisruptionBudget.enabled (gt (int $c.replicas) (int $c.podDisruptionBudget.minAvailable)) }}
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: {{ $name }}
  labels:
    {{- include "dusk.labels" . | nindent 4 }}
    app.kubernetes.io/component: coordinator
spec:
  minAvailable: {{ $c.podDisruptionBudget.minAvailable }}
  selector:
    matchLabels:
      {{- $selector | nindent 6 }}
{{- end }}
{{- end }}
