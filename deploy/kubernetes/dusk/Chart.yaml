apiVersion: v2
name: dusk
description: >-
  The dusk render farm on Kubernetes: coordinator replicas over one
  PostgreSQL database and one S3 bucket, and render workers scaled on the
  task queue by KEDA (down to zero), each finishing its tile before it stops.
type: application
version: 0.1.0
appVersion: "0.1.0"
kubeVersion: ">=1.25.0-0"
keywords:
  - rendering
  - ray-tracing
  - render-farm
  - keda
