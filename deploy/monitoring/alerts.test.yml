# Unit tests of alerts.yml: `promtool test rules alerts.test.yml`
# (tests/test_deploy_units.py runs it when promtool is installed). Each case
# feeds made-up series, one sample a minute, and says which alerts fire with
# which labels and annotations (promtool compares both exactly: a changed
# summary or description must be changed here too).
rule_files:
  - alerts.yml

evaluation_interval: 1m

tests:
  # One replica of three stops answering; the other two carry on.
  - interval: 1m
    input_series:
      - series: 'up{job="dusk-coordinator", instance="farm-a:8470"}'
        values: "1 1 0 0 0 0 0"
      - series: 'up{job="dusk-coordinator", instance="farm-b:8470"}'
        values: "1x6"
      - series: 'up{job="dusk-coordinator", instance="farm-c:8470"}'
        values: "1x6"
    alert_rule_test:
      - eval_time: 3m
        alertname: DuskCoordinatorDown
        exp_alerts: []
      - eval_time: 5m
        alertname: DuskCoordinatorDown
        exp_alerts:
          - exp_labels: {severity: warning, job: dusk-coordinator, instance: "farm-a:8470"}
            exp_annotations:
              summary: "dusk coordinator replica farm-a:8470 is not answering /metrics"
              description: "Prometheus could not scrape farm-a:8470 for 2 minutes. Workers and clients fail over to the other replicas, so the farm keeps rendering, but with one replica fewer. On the machine: `systemctl status dusk-coordinator` and `journalctl -u dusk-coordinator`. /metrics also fails while the replica cannot reach the database: if DuskReplicaNotReady fires for it too, the process is up and PostgreSQL or S3 is the problem."
      - eval_time: 5m
        alertname: DuskAllCoordinatorsDown
        exp_alerts: []

  # Every replica down.
  - interval: 1m
    input_series:
      - series: 'up{job="dusk-coordinator", instance="farm-a:8470"}'
        values: "1 0 0 0"
      - series: 'up{job="dusk-coordinator", instance="farm-b:8470"}'
        values: "1 0 0 0"
    alert_rule_test:
      - eval_time: 3m
        alertname: DuskAllCoordinatorsDown
        exp_alerts:
          - exp_labels: {severity: critical}
            exp_annotations:
              summary: "no dusk coordinator replica is answering"
              description: "Every replica has failed its scrape for a minute (or none is configured): the farm is stopped. Workers keep retrying and lose nothing they uploaded; clients get connection errors. Check PostgreSQL first (every replica needs it to start and to answer /metrics), then the replicas' journals (`journalctl -u dusk-coordinator`), then the load balancer or DNS in front."

  # A replica loses its database: /v1/ready answers 503.
  - interval: 1m
    input_series:
      - series: 'probe_success{job="dusk-ready", instance="https://farm-b:8470/v1/ready"}'
        values: "1 0 0 0 0"
    alert_rule_test:
      - eval_time: 4m
        alertname: DuskReplicaNotReady
        exp_alerts:
          - exp_labels: {severity: warning, job: dusk-ready, instance: "https://farm-b:8470/v1/ready"}
            exp_annotations:
              summary: "dusk replica https://farm-b:8470/v1/ready is not ready"
              description: "GET /v1/ready has not answered 200 for 2 minutes: the replica cannot reach the database or the bucket (the 503 body says which: `curl --cacert ca.pem https://farm-b:8470/v1/ready`), or the process is down. A load balancer takes it out of rotation meanwhile. If every replica is not ready, the shared PostgreSQL or S3 is down."

  # Tasks queued on two replicas (the same value from the shared store), and
  # tiles stop arriving at minute 10: the alert needs 15 minutes without a
  # tile, then 5 more.
  - interval: 1m
    input_series:
      - series: 'dusk_queue_depth{job="dusk-coordinator", instance="farm-a:8470"}'
        values: "40x40"
      - series: 'dusk_queue_depth{job="dusk-coordinator", instance="farm-b:8470"}'
        values: "40x40"
      - series: 'dusk_tiles_accepted_total{job="dusk-coordinator", instance="farm-a:8470"}'
        values: "0+3x10 30x30"
      - series: 'dusk_tiles_accepted_total{job="dusk-coordinator", instance="farm-b:8470"}'
        values: "0+2x10 20x30"
    alert_rule_test:
      - eval_time: 20m
        alertname: DuskQueueNotDraining
        exp_alerts: []
      - eval_time: 31m
        alertname: DuskQueueNotDraining
        exp_alerts:
          - exp_labels: {severity: warning}
            exp_annotations:
              summary: "40 tasks are queued but no tile was accepted for 20 minutes"
              description: "Runnable jobs have queued tasks and no replica has accepted a tile for 20 minutes. `dusk jobs`, then `dusk status JOB`: its warning says whether no worker is of the job's renderer build (workers were upgraded mid-job: run workers of the old build, or submit the job again) or has the tags it requires (`--requires`; start workers with DUSK_WORKER_TAGS), and which workers were heard from. If no workers are, see DuskWorkerSilent. Tiles that take longer than 20 minutes each also trip this: split the frames finer (--tile)."

  # An empty queue with no tiles is an idle farm, not an alert.
  - interval: 1m
    input_series:
      - series: 'dusk_queue_depth{job="dusk-coordinator", instance="farm-a:8470"}'
        values: "0x40"
      - series: 'dusk_tiles_accepted_total{job="dusk-coordinator", instance="farm-a:8470"}'
        values: "7x40"
    alert_rule_test:
      - eval_time: 40m
        alertname: DuskQueueNotDraining
        exp_alerts: []

  # Worker w1 fails over from farm-a to farm-b at minute 3 and carries on
  # (farm-a's entry goes stale, farm-b's is fresh); w2 stops at minute 2.
  # Values are unix times; the test's clock starts at 0.
  - interval: 1m
    input_series:
      - series: 'dusk_worker_last_seen_seconds{job="dusk-coordinator", instance="farm-a:8470", worker="w1"}'
        values: "0 60 120 120x10"
      - series: 'dusk_worker_last_seen_seconds{job="dusk-coordinator", instance="farm-b:8470", worker="w1"}'
        values: "_ _ _ 180+60x10"
      - series: 'dusk_worker_last_seen_seconds{job="dusk-coordinator", instance="farm-a:8470", worker="w2"}'
        values: "0 60 120x11"
    alert_rule_test:
      - eval_time: 7m
        alertname: DuskWorkerSilent
        exp_alerts: []
      - eval_time: 9m
        alertname: DuskWorkerSilent
        exp_alerts:
          - exp_labels: {severity: warning, worker: w2}
            exp_annotations:
              summary: "dusk worker w2 has not been heard from for 5 minutes"
              description: "A running worker asks for work every few seconds even when idle, so it is stopped, crashed, or cannot reach any replica (network, TLS: its journal says why, `journalctl -u 'dusk-worker*'`). Its task, if any, went back to the queue when its lease expired. A worker taken out of the farm on purpose stays in the replicas' counters until they restart: silence it or restart the replicas one at a time. (Workers started without the units' stable --name get a new HOSTNAME-PID name at every start and leave the old one behind.)"

  # w1 fails three tasks within a few minutes (counted by two replicas).
  - interval: 1m
    input_series:
      - series: 'dusk_worker_failures_total{job="dusk-coordinator", instance="farm-a:8470", worker="w1"}'
        values: "0 0 1 2 2 2"
      - series: 'dusk_worker_failures_total{job="dusk-coordinator", instance="farm-b:8470", worker="w1"}'
        values: "_ _ 0 0 1 1"
      - series: 'dusk_worker_failures_total{job="dusk-coordinator", instance="farm-a:8470", worker="w2"}'
        values: "0 0 0 0 0 1"
    alert_rule_test:
      - eval_time: 5m
        alertname: DuskWorkerFailing
        exp_alerts:
          - exp_labels: {severity: warning, worker: w1}
            exp_annotations:
              summary: "dusk worker w1 failed 3 tasks in 15 minutes"
              description: "The worker reported tasks as failed (the scene or a mesh did not load or render on it). `dusk status JOB` shows the job's last error with the renderer's message. If every worker fails the same job, the job is at fault and fails after its attempt limit (3); if only this one fails, look at the machine (memory, disk for the asset cache, its journal). A worker that failed 3 of a job's tasks is given none of that job's tasks again."

  # The first failed job appears at minute 20 (dusk_jobs has no failed
  # series before it); the alert clears 15 minutes later.
  - interval: 1m
    input_series:
      - series: 'dusk_queue_depth{job="dusk-coordinator", instance="farm-a:8470"}'
        values: "5x60"
      - series: 'dusk_jobs{job="dusk-coordinator", instance="farm-a:8470", state="running"}'
        values: "2x60"
      - series: 'dusk_jobs{job="dusk-coordinator", instance="farm-a:8470", state="failed"}'
        values: "_x20 1x40"
    alert_rule_test:
      - eval_time: 19m
        alertname: DuskJobsFailed
        exp_alerts: []
      - eval_time: 21m
        alertname: DuskJobsFailed
        exp_alerts:
          - exp_labels: {severity: warning}
            exp_annotations:
              summary: "a dusk job failed in the last 15 minutes (1 failed jobs now)"
              description: "More jobs are in state failed than 15 minutes ago (the alert clears by itself 15 minutes later). `dusk jobs` lists them and `dusk status JOB` gives the error (which frame, the renderer's message). Fix the scene or the assets and `dusk retry JOB`, or `dusk delete JOB`."
      - eval_time: 40m
        alertname: DuskJobsFailed
        exp_alerts: []

  # Prometheus restarting beside an old failed job is not a new failure.
  - interval: 1m
    input_series:
      - series: 'dusk_queue_depth{job="dusk-coordinator", instance="farm-a:8470"}'
        values: "5x20"
      - series: 'dusk_jobs{job="dusk-coordinator", instance="farm-a:8470", state="failed"}'
        values: "1x20"
    alert_rule_test:
      - eval_time: 5m
        alertname: DuskJobsFailed
        exp_alerts: []

  # Workers lease 10 tasks a minute and deliver 2 tiles: leases are lost.
  - interval: 1m
    input_series:
      - series: 'dusk_worker_leases_total{job="dusk-coordinator", instance="farm-a:8470", worker="w1"}'
        values: "0+10x60"
      - series: 'dusk_worker_tiles_total{job="dusk-coordinator", instance="farm-a:8470", worker="w1"}'
        values: "0+2x60"
    alert_rule_test:
      - eval_time: 50m
        alertname: DuskLeasesWasted
        exp_alerts:
          - exp_labels: {severity: warning}
            exp_annotations:
              summary: "most dusk leases end without a tile"
              description: "Over the last 30 minutes workers leased more than twice as many tasks as they delivered tiles: work is being rendered and thrown away. Leases are lost when heartbeats do not arrive in time (network between workers and replicas, overloaded replicas or database: lease latency), when workers fail tasks (see DuskWorkerFailing), or when workers are stopped mid-tile. Check the replicas' logs for \"leases expired\" and the workers' for stale_lease."
