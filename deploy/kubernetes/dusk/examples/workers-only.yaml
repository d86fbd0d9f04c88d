# Workers only, for a farm whose coordinators another release runs: a second
# pool of render nodes, or workers of the previous image kept while the jobs
# it started finish (README.md, "Upgrades"). They use the farm's token Secret
# (the worker token only) and scale on the farm's database, counting only
# the jobs their build started.
#
#   helm install farm-old deploy/kubernetes/dusk -f deploy/kubernetes/dusk/examples/workers-only.yaml

image:
  repository: registry.example.com/render/dusk
  tag: "0.0.9"

coordinator:
  enabled: false

worker:
  coordinators:
    - http://farm-dusk-coordinator:8470
  threads: 4
  memory: 4Gi

autoscaling:
  trigger: postgresql
  maxReplicas: 8
  postgresql:
    # The build these workers log when they start (dusk status JOB shows a
    # job's): they scale for the jobs it started and no others.
    build: dusk-renderer 0.0.9+5d41402abc4b
    unstartedJobs: false
