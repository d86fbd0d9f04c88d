# Values of the dusk chart, field by field. README.md beside this file tells
# the whole story: installing, the three Secrets, scaling, SIGTERM, upgrades.
#
# By default the chart creates no Secret: it reads three that you create
# before installing (README.md, "Install"), so no password or token ever
# sits in a values file. Set a group's `existingSecret` to "" and fill in
# its values for the chart to create that Secret instead
# (examples/external.yaml does so).

# The image holding dusk-coordinator, dusk-worker and dusk-render (the
# repository's Dockerfile). Coordinator and workers run the same image.
image:
  # Registry and repository, e.g. registry.example.com/render/dusk.
  repository: dusk
  # Tag; empty means the chart's appVersion. Every worker of a farm must
  # run one renderer build (a job's tasks go only to workers of the build
  # that started it), so give a fixed tag or a digest, never "latest".
  tag: ""
  # Pull by digest instead of by tag (sha256:...) when set.
  digest: ""
  # When the kubelet pulls: IfNotPresent suits fixed tags.
  pullPolicy: IfNotPresent

# Secrets for pulling the image: a list of {name: SECRET}.
imagePullSecrets: []

# Names: objects are called RELEASE-dusk-coordinator etc.; nameOverride
# replaces "dusk", fullnameOverride replaces "RELEASE-dusk".
nameOverride: ""
fullnameOverride: ""

# Labels added to every object the chart makes.
commonLabels: {}

# The farm's two bearer tokens (coordinator/API.md, "Authentication").
# Coordinators get both; workers get the worker token only.
tokens:
  # A Secret you made, holding both tokens under the keys below, e.g.
  #   kubectl create secret generic dusk-tokens \
  #     --from-literal=client-token=$(openssl rand -hex 32) \
  #     --from-literal=worker-token=$(openssl rand -hex 32)
  # "" makes the chart create RELEASE-dusk-tokens from `client` and `worker`.
  existingSecret: dusk-tokens
  clientTokenKey: client-token
  workerTokenKey: worker-token
  # The tokens themselves, used only when existingSecret is "" (both needed).
  client: ""
  worker: ""

# The PostgreSQL database every coordinator replica shares (deploy/README.md,
# "What a replica needs": PostgreSQL 10 or later, an empty database of its
# own; the tables are created and migrated on start).
database:
  # A Secret you made, holding the URL
  # postgres://USER:PASSWORD@HOST:5432/DB under `existingSecretKey`.
  # "" makes the chart create RELEASE-dusk-database from `url`.
  existingSecret: dusk-database
  existingSecretKey: url
  # The URL itself, used only when existingSecret is "".
  url: ""
  # Connections each replica keeps (--database-pool), plus one for LISTEN:
  # coordinator.replicas × (pool + 1) must fit the server's max_connections
  # (100 by default), besides KEDA's one and admin sessions.
  pool: 16

# The S3-compatible bucket for assets, tiles and frames. Only coordinators
# touch it: workers fetch assets through the coordinator.
objects:
  # --objects: s3://BUCKET/PREFIX.
  url: s3://dusk/farm
  # --s3-endpoint: the S3 endpoint URL; "" means AWS itself. Requests are
  # path-style, so any S3-compatible store works.
  endpoint: ""
  # AWS_REGION.
  region: us-east-1
  # --s3-allow-http: plain http to a non-loopback endpoint (an in-cluster
  # object store on a trusted network). Leave false for https endpoints.
  allowHttp: false
  # A Secret you made with an access key under the two keys below (the
  # coordinator reads static keys, AWS_ACCESS_KEY_ID and
  # AWS_SECRET_ACCESS_KEY, not web-identity tokens such as IRSA's).
  # "" makes the chart create RELEASE-dusk-s3 from the two values after.
  existingSecret: dusk-s3
  accessKeyIdKey: access-key-id
  secretAccessKeyKey: secret-access-key
  # Used only when existingSecret is "" (both needed).
  accessKeyId: ""
  secretAccessKey: ""

# Security settings shared by every pod: the image's user dusk (10001),
# nothing writable but the emptyDirs the chart mounts.
podSecurityContext:
  runAsNonRoot: true
  runAsUser: 10001
  runAsGroup: 10001
  fsGroup: 10001
  seccompProfile:
    type: RuntimeDefault
securityContext:
  allowPrivilegeEscalation: false
  readOnlyRootFilesystem: true
  capabilities:
    drop: ["ALL"]

coordinator:
  # false leaves the coordinator out: a release of workers only, given
  # worker.coordinators (a second worker pool, or workers of another build
  # while old jobs finish; README.md, "Upgrades").
  enabled: true
  # Replicas over the one database and bucket; every replica serves every
  # route. Two survive the loss of one (and a node drain, with the PDB).
  replicas: 2
  # The port the coordinator listens on and the Service exposes.
  port: 8470
  # --lease-seconds: how long a lease lasts without a heartbeat (workers
  # heartbeat every third of it). Replica clocks must agree well within it.
  leaseSeconds: 30
  # RUST_LOG for the coordinator, e.g. "info" or "dusk_coordinator=debug";
  # "" keeps the program's default.
  logLevel: ""
  # Further command-line flags, e.g. ["--max-attempts", "5"].
  extraArgs: []
  # Further environment variables (a list of EnvVar).
  extraEnv: []
  # CPU and memory of a replica: it does no rendering, only bookkeeping,
  # PNG assembly and transfers.
  resources:
    requests:
      cpu: 250m
      memory: 512Mi
    limits:
      # Frames being assembled are held in memory until written.
      memory: 2Gi
  # Size limit of the --data emptyDir (DATA/address and small files only:
  # the state is in PostgreSQL and S3, so losing it loses nothing).
  dataSizeLimit: 256Mi
  # Seconds between SIGTERM and SIGKILL when a replica is stopped.
  terminationGracePeriodSeconds: 60
  # Probes. Liveness is GET /v1/health (the process is up; it never looks
  # at the database, so a database blip restarts nothing); readiness is
  # GET /v1/ready (200 only while PostgreSQL and the bucket answer, each
  # checked within 3 s), so a replica that cannot reach them leaves the
  # Service until it can. The startup probe gives a first start time to
  # migrate the schema before liveness counts.
  startupProbe:
    periodSeconds: 5
    timeoutSeconds: 3
    failureThreshold: 60
  livenessProbe:
    periodSeconds: 10
    timeoutSeconds: 3
    failureThreshold: 6
  readinessProbe:
    periodSeconds: 5
    timeoutSeconds: 5
    failureThreshold: 2
  podDisruptionBudget:
    # At least minAvailable replicas through node drains; made only when
    # replicas > minAvailable, so a single replica never blocks a drain.
    enabled: true
    minAvailable: 1
  service:
    # ClusterIP for workers in the cluster; clients outside reach it
    # through the ingress below, or make this LoadBalancer.
    type: ClusterIP
    # Annotations of the Service (e.g. for a cloud load balancer).
    annotations: {}
  serviceAccount:
    # A ServiceAccount of its own, with no API token mounted (the
    # coordinator never talks to Kubernetes).
    create: true
    # The name to use; "" means RELEASE-dusk-coordinator. With create:
    # false, an existing one ("" means the namespace's default).
    name: ""
    # Annotations of the ServiceAccount.
    annotations: {}
  # Extra annotations and labels of the coordinator pods.
  podAnnotations: {}
  podLabels: {}
  # Scheduling, as in a pod spec. affinity {} means: prefer replicas on
  # different nodes.
  nodeSelector: {}
  tolerations: []
  affinity: {}
  topologySpreadConstraints: []

# An Ingress to the coordinator for clients outside the cluster (dusk
# --coordinator https://HOST). The chart runs the coordinator on plain HTTP
# inside the cluster (no --tls-cert): terminate TLS here.
ingress:
  enabled: false
  # The IngressClass; "" means the cluster's default.
  className: ""
  # e.g. nginx.ingress.kubernetes.io/proxy-body-size: 256m for large
  # assets (the coordinator takes up to 256 MiB).
  annotations: {}
  # The host name clients use; "" matches any.
  host: ""
  # The TLS Secret for host; "" serves plain http.
  tlsSecretName: ""

worker:
  # false leaves the workers out (a release of coordinators only).
  enabled: true
  # --threads: render threads per worker. The pod requests and is limited
  # to this many CPUs (requests = limits, and memory likewise: Guaranteed
  # QoS, so the CPU manager may give it whole cores).
  threads: 2
  # Memory per worker (request and limit): the scene's BVH, the last two
  # jobs' prepared scenes, the tile being rendered.
  memory: 2Gi
  # --cache-limit-mib: the asset cache is kept under this many MiB, least
  # recently used assets deleted first.
  cacheLimitMiB: 4096
  # The cache can run over its limit by the assets in use, so its emptyDir's
  # sizeLimit (past which the kubelet evicts the pod) is cacheLimitMiB plus
  # this. The pod requests that much ephemeral storage.
  cacheHeadroomMiB: 1024
  # The coordinator URLs workers are given (--coordinator), tried in order.
  # [] means this release's Service, http://RELEASE-dusk-coordinator:PORT.
  coordinators: []
  # Seconds Kubernetes waits between SIGTERM and SIGKILL. On SIGTERM a
  # worker finishes and uploads the tile in hand, then exits (at once if
  # idle), so this must outlast the longest tile: tiles of the flagship
  # take a few seconds to a minute. A tile still rendering at SIGKILL is
  # not lost: its lease lapses (coordinator.leaseSeconds) and another
  # worker renders it again, with the same bytes.
  terminationGracePeriodSeconds: 600
  # Workers when autoscaling is off; with it on, KEDA owns the count and the
  # Deployment has no replicas field (so an upgrade never resets it).
  replicas: 2
  # RUST_LOG for workers; "" keeps the default (one line per task).
  logLevel: ""
  # Further dusk-worker flags (e.g. a pool's tags) and environment variables.
  extraArgs: []
  extraEnv: []
  podDisruptionBudget:
    # Node drains take at most this share of the workers at once (each
    # finishes its tile first). Scaling by KEDA is not limited by it.
    enabled: true
    maxUnavailable: 50%
  serviceAccount:
    # Like coordinator.serviceAccount; "" means RELEASE-dusk-worker.
    create: true
    name: ""
    annotations: {}
  # Extra annotations and labels of the worker pods.
  podAnnotations: {}
  podLabels: {}
  # Scheduling, as in a pod spec (e.g. render nodes only).
  nodeSelector: {}
  tolerations: []
  affinity: {}
  topologySpreadConstraints: []

# A KEDA ScaledObject sizing the worker Deployment to the work outstanding
# (needs KEDA 2.x in the cluster; schemas/README.md names the CRD version
# the chart is checked against). README.md, "Scaling", explains the choice
# of trigger and why a worker is never killed mid-tile.
autoscaling:
  enabled: true
  # What KEDA reads:
  #   postgresql   the farm's database: queued and leased tasks of runnable
  #                jobs (KEDA needs a connection; a read-only user will do)
  #   metrics-api  the coordinator's GET /metrics, dusk_queue_depth (queued
  #                tasks only), with the worker token; needs nothing else
  #   prometheus   a Prometheus server that scrapes the coordinators
  trigger: postgresql
  # Workers when there is nothing to do: 0 lets the farm scale to zero.
  minReplicas: 0
  # The most workers KEDA starts (mind the cluster's CPUs: threads each).
  maxReplicas: 10
  # Outstanding tasks per worker: a worker renders one task at a time, so
  # 1 asks for a worker per task (up to maxReplicas).
  tasksPerWorker: 1
  # The farm wakes from zero when outstanding tasks exceed this.
  activationTasks: 0
  # Seconds between KEDA's looks at the trigger.
  pollingInterval: 15
  # Seconds with no work before the last worker goes (scale to zero).
  cooldownPeriod: 300
  # The HPA's scale-down behaviour: a recommendation must hold for the
  # window before workers are removed, then at most `pods` every
  # `periodSeconds`. Each removed worker finishes its tile first.
  scaleDown:
    stabilizationWindowSeconds: 300
    pods: 2
    periodSeconds: 60
  # Scale-up: at once, up to `pods` new workers every `periodSeconds`.
  scaleUp:
    stabilizationWindowSeconds: 0
    pods: 4
    periodSeconds: 30
  # KEDA's fallback when the trigger fails failureThreshold times in a row:
  # hold `replicas` workers. {} keeps the current count.
  fallback: {}
  postgresql:
    # The SQL KEDA runs; one number: tasks queued or leased (being
    # rendered) in runnable jobs. Counting leased tasks keeps the workers
    # that hold them wanted while they render.
    query: >-
      SELECT COUNT(*) FROM tasks t JOIN jobs j ON j.id = t.job_id
      WHERE t.state IN ('queued', 'leased') AND j.state IN ('queued', 'running')
    # A renderer build, e.g. "dusk-renderer 0.1.0+3fa2c1d09e7b" (a worker
    # logs its own when it starts): count only the tasks of jobs that build
    # started (appended to the query as AND (j.build = '...' ...)), for two
    # worker releases of different builds side by side (README.md,
    # "Upgrades"). "" counts every job.
    build: ""
    # With build set: also count jobs no worker has leased from yet (either
    # build may start them). false for a release kept only to finish the
    # jobs its build started.
    unstartedJobs: true
    # The Secret and key holding KEDA's connection URL
    # (postgres://USER:PASSWORD@HOST:5432/DB?sslmode=...); "" means the
    # coordinators' (database above). A user with SELECT on tasks and jobs
    # is enough.
    existingSecret: ""
    existingSecretKey: url
  metricsApi:
    # The URL KEDA reads; "" means http://RELEASE-dusk-coordinator:PORT/metrics.
    url: ""
  prometheus:
    # The Prometheus server KEDA asks, e.g. http://prometheus.monitoring:9090.
    serverAddress: ""
    # Every replica reports the same (store-wide) gauges, hence max().
    # (`or vector(0)`: no leased series must not hide the queue).
    query: max(dusk_queue_depth) + (max(dusk_tasks{state="leased"}) or vector(0))
    # A TriggerAuthentication of yours for the Prometheus server; "" = none.
    authenticationRef: ""
