# Prometheus alert rules for a dusk farm (deploy/README.md, "What to
# monitor"). Load with `rule_files: [alerts.yml]` (prometheus.yml beside this
# file scrapes every coordinator replica as job "dusk-coordinator" and probes
# their /v1/ready through the blackbox exporter as job "dusk-ready").
#
# The metrics are the coordinator's /metrics (coordinator/API.md, "Metrics"):
# dusk_tasks, dusk_queue_depth and dusk_jobs come from the shared store, so
# every replica reports the same values (max() below, not sum()); the
# counters and dusk_tiles_per_second are each replica's own since it started
# (sum() over replicas); dusk_worker_last_seen_seconds is per replica too,
# and a worker talks to one replica at a time (max by (worker)).
#
# Checked by tests/test_deploy_units.py (every metric and label used here is
# one the coordinator exports) and, where promtool is installed, by
# `promtool check rules` and the cases in alerts.test.yml.

groups:
  - name: dusk-coordinators
    rules:
      - alert: DuskCoordinatorDown
        expr: up{job="dusk-coordinator"} == 0
        for: 2m
        labels:
          severity: warning
        annotations:
          summary: "dusk coordinator replica {{ $labels.instance }} is not answering /metrics"
          description: >-
            Prometheus could not scrape {{ $labels.instance }} for 2 minutes.
            Workers and clients fail over to the other replicas, so the farm
            keeps rendering, but with one replica fewer. On the machine:
            `systemctl status dusk-coordinator` and `journalctl -u
            dusk-coordinator`. /metrics also fails while the replica cannot
            reach the database: if DuskReplicaNotReady fires for it too, the
            process is up and PostgreSQL or S3 is the problem.

      - alert: DuskAllCoordinatorsDown
        expr: sum(up{job="dusk-coordinator"}) == 0 or absent(up{job="dusk-coordinator"})
        for: 1m
        labels:
          severity: critical
        annotations:
          summary: "no dusk coordinator replica is answering"
          description: >-
            Every replica has failed its scrape for a minute (or none is
            configured): the farm is stopped. Workers keep retrying and lose
            nothing they uploaded; clients get connection errors. Check
            PostgreSQL first (every replica needs it to start and to answer
            /metrics), then the replicas' journals (`journalctl -u
            dusk-coordinator`), then the load balancer or DNS in front.

      - alert: DuskReplicaNotReady
        expr: probe_success{job="dusk-ready"} == 0
        for: 2m
        labels:
          severity: warning
        annotations:
          summary: "dusk replica {{ $labels.instance }} is not ready"
          description: >-
            GET /v1/ready has not answered 200 for 2 minutes: the replica
            cannot reach the database or the bucket (the 503 body says which:
            `curl --cacert ca.pem {{ $labels.instance }}`), or the process is
            down. A load balancer takes it out of rotation meanwhile. If every
            replica is not ready, the shared PostgreSQL or S3 is down.

  - name: dusk-work
    rules:
      - alert: DuskQueueNotDraining
        expr: >-
          max(dusk_queue_depth) > 0
          and on() sum(increase(dusk_tiles_accepted_total[15m])) == 0
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "{{ $value }} tasks are queued but no tile was accepted for 20 minutes"
          description: >-
            Runnable jobs have queued tasks and no replica has accepted a
            tile for 20 minutes. `dusk jobs`, then `dusk status JOB`: its
            warning says whether no worker is of the job's renderer build
            (workers were upgraded mid-job: run workers of the old build, or
            submit the job again) or has the tags it requires (`--requires`; start workers
            with DUSK_WORKER_TAGS), and which workers were heard from. If no
            workers are, see DuskWorkerSilent. Tiles that take longer than
            20 minutes each also trip this: split the frames finer (--tile).

      - alert: DuskWorkerSilent
        expr: time() - max by (worker) (dusk_worker_last_seen_seconds) > 300
        for: 1m
        labels:
          severity: warning
        annotations:
          summary: "dusk worker {{ $labels.worker }} has not been heard from for 5 minutes"
          description: >-
            A running worker asks for work every few seconds even when idle,
            so it is stopped, crashed, or cannot reach any replica (network,
            TLS: its journal says why, `journalctl -u 'dusk-worker*'`). Its
            task, if any, went back to the queue when its lease expired. A
            worker taken out of the farm on purpose stays in the replicas'
            counters until they restart: silence it or restart the replicas
            one at a time. (Workers started without the units' stable --name
            get a new HOSTNAME-PID name at every start and leave the old
            one behind.)

      - alert: DuskWorkerFailing
        expr: sum by (worker) (increase(dusk_worker_failures_total[15m])) >= 3
        for: 0m
        labels:
          severity: warning
        annotations:
          summary: "dusk worker {{ $labels.worker }} failed {{ printf \"%.0f\" $value }} tasks in 15 minutes"
          description: >-
            The worker reported tasks as failed (the scene or a mesh did not
            load or render on it). `dusk status JOB` shows the job's last
            error with the renderer's message. If every worker fails the same
            job, the job is at fault and fails after its attempt limit (3);
            if only this one fails, look at the machine (memory, disk for
            the asset cache, its journal). A worker that failed 3 of a job's
            tasks is given none of that job's tasks again.

      - alert: DuskJobsFailed
        expr: >-
          (max(dusk_jobs{state="failed"}) or vector(0))
          > (max(dusk_jobs{state="failed"} offset 15m) or vector(0))
          and on() count(dusk_queue_depth offset 15m) > 0
        for: 0m
        labels:
          severity: warning
        annotations:
          summary: "a dusk job failed in the last 15 minutes ({{ $value }} failed jobs now)"
          description: >-
            More jobs are in state failed than 15 minutes ago (the alert
            clears by itself 15 minutes later). `dusk jobs` lists them and
            `dusk status JOB` gives the error (which frame, the renderer's
            message). Fix the scene or the assets and `dusk retry JOB`, or
            `dusk delete JOB`.

      - alert: DuskLeasesWasted
        expr: >-
          sum(increase(dusk_worker_leases_total[30m]))
          > 2 * sum(increase(dusk_worker_tiles_total[30m])) + 20
        for: 15m
        labels:
          severity: warning
        annotations:
          summary: "most dusk leases end without a tile"
          description: >-
            Over the last 30 minutes workers leased more than twice as many
            tasks as they delivered tiles: work is being rendered and thrown
            away. Leases are lost when heartbeats do not arrive in time
            (network between workers and replicas, overloaded replicas or
            database: lease latency), when workers fail tasks (see
            DuskWorkerFailing), or when workers are stopped mid-tile. Check
            the replicas' logs for "leases expired" and the workers' for
            stale_lease.
