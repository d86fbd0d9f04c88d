#!/usr/bin/env python3
"""Renders the dusk Helm chart into committed manifests, and copies the KEDA
CRD schemas the tests check them against (`make deploy-check`).

    python3 deploy/kubernetes/render.py --helm .tools/helm-v4.3.2/helm

renders the chart (deploy/kubernetes/dusk) with its default values into
rendered/default.yaml and with each examples/NAME.yaml into
rendered/NAME.yaml; copies KEDA's ScaledObject and TriggerAuthentication
CRDs from the Go module github.com/kedacore/keda/v2 (through `go mod
download`) into schemas/; and records in rendered/SOURCES.json a hash of the
chart's sources and of every rendered file, which tests/test_manifests.py
recomputes (make test cannot run Helm). It exits 1, naming them, when any
file it writes differs from what was there: the rendered files were stale
(they are rewritten, so review and commit them).

Standard-library Python only; `chart_digest` is imported by the tests.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import re
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
CHART = HERE / "dusk"
RENDERED = HERE / "rendered"
SCHEMAS = HERE / "schemas"
SOURCES = RENDERED / "SOURCES.json"

HELM_VERSION = "v4.3.2"
KEDA_MODULE = "github.com/kedacore/keda/v2"
KEDA_VERSION = "v2.21.0"
KEDA_CRDS = ("keda.sh_scaledobjects.yaml", "keda.sh_triggerauthentications.yaml")
# The scalers the chart can use, and the KEDA sources that declare their
# parameters (Go struct tags `keda:"name=..., order=..."`): a trigger's
# metadata is a free map to the CRD, so the names are checked against these.
KEDA_SCALERS = {
    "postgresql": "pkg/scalers/postgresql_scaler.go",
    "metrics-api": "pkg/scalers/metrics_api_scaler.go",
    "prometheus": "pkg/scalers/prometheus_scaler.go",
}
KEDA_AUTH = "pkg/scalers/authentication/authentication_types.go"
TRIGGER_PARAMETERS = "keda-trigger-parameters.json"

# Every render is `helm template RELEASE CHART --namespace NAMESPACE [-f EXAMPLE]`.
RELEASE = "farm"
NAMESPACE = "render"
# The Kubernetes version Helm renders for (.Capabilities; the chart does not
# branch on it) and the one the tests validate against first.
KUBE_VERSION = "1.30.0"

# What decides the rendered output, besides Helm itself: the chart's files
# but its README (documentation only).
IGNORED = {"README.md"}


def chart_files() -> list[Path]:
    """The chart's source files, sorted, as the digest covers them."""
    return sorted(
        p
        for p in CHART.rglob("*")
        if p.is_file() and p.relative_to(CHART).as_posix() not in IGNORED
    )


def chart_digest() -> str:
    """SHA-256 over the chart's sources: each file's path and bytes."""
    h = hashlib.sha256()
    for p in chart_files():
        h.update(p.relative_to(CHART).as_posix().encode())
        h.update(b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def renders() -> dict[str, Path | None]:
    """rendered/NAME.yaml -> the values file it is rendered with (None: defaults)."""
    out: dict[str, Path | None] = {"default.yaml": None}
    for example in sorted((CHART / "examples").glob("*.yaml")):
        out[example.name] = example
    return out


def helm_template(helm: str, values: Path | None) -> str:
    cmd = [
        helm,
        "template",
        RELEASE,
        str(CHART),
        "--namespace",
        NAMESPACE,
        "--kube-version",
        KUBE_VERSION,
    ]
    if values is not None:
        cmd += ["--values", str(values)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed:\n{done.stderr}")
    return done.stdout


def helm_module_version(go: str, helm: str) -> str:
    """The helm.sh/helm module version the binary was built from (go version -m)."""
    done = subprocess.run([go, "version", "-m", helm], capture_output=True, text=True)
    for line in done.stdout.splitlines():
        fields = line.split()
        if (
            len(fields) >= 3
            and fields[0] == "mod"
            and fields[1].startswith("helm.sh/helm/")
        ):
            return fields[2]
    sys.exit(
        f"{helm}: cannot tell its Helm version (go version -m): {done.stderr.strip()}"
    )


def keda_dir(go: str) -> Path:
    done = subprocess.run(
        [go, "mod", "download", "-json", f"{KEDA_MODULE}@{KEDA_VERSION}"],
        capture_output=True,
        text=True,
        cwd="/",
    )
    info = json.loads(done.stdout or "{}")
    if done.returncode != 0 or "Dir" not in info:
        sys.exit(
            f"go mod download {KEDA_MODULE}@{KEDA_VERSION}: {info.get('Error', done.stderr)}"
        )
    return Path(info["Dir"])


def keda_tags(source: str) -> list[dict[str, object]]:
    """The parameters a KEDA Go source declares: names (aliases), orders
    (triggerMetadata, authParams, resolvedEnv) and whether one is required."""
    params = []
    for tag in re.findall(r'`keda:"([^"]*)"`', source):
        fields = [f.strip() for f in tag.split(",")]
        names: list[str] = []
        orders: list[str] = []
        required = True
        for f in fields:
            key, _, value = f.partition("=")
            if key == "name":
                names = value.split(";")
            elif key == "order":
                orders = value.split(";")
            elif key in ("optional", "default", "deprecated"):
                required = False
        if names:
            params.append({"names": names, "orders": orders, "required": required})
    return params


def keda_trigger_parameters(root: Path) -> dict[str, object]:
    """For each scaler: the metadata and TriggerAuthentication parameter
    names it accepts, and the metadata it requires."""
    auth = keda_tags((root / KEDA_AUTH).read_text())
    scalers: dict[str, object] = {}
    for scaler, path in KEDA_SCALERS.items():
        source = (root / path).read_text()
        own = keda_tags(source)
        shared = auth if "authentication.Config" in source else []
        metadata: set[str] = set()
        auth_params: set[str] = set()
        for p in own + shared:
            names = p["names"]
            assert isinstance(names, list)
            if "triggerMetadata" in p["orders"]:  # type: ignore[operator]
                metadata.update(names)
            if "authParams" in p["orders"]:  # type: ignore[operator]
                auth_params.update(names)
            # resolvedEnv: the metadata may name a container variable instead.
            if "resolvedEnv" in p["orders"]:  # type: ignore[operator]
                metadata.update(f"{n}FromEnv" for n in names)
        required = [
            p["names"]
            for p in own
            if p["required"] and p["orders"] == ["triggerMetadata"]
        ]
        scalers[scaler] = {
            "source": path,
            "metadata": sorted(metadata),
            "authParams": sorted(auth_params),
            "requiredMetadata": required,
        }
    return {
        "from": f"{KEDA_MODULE}@{KEDA_VERSION} (deploy/kubernetes/render.py, make deploy-check)",
        "scalers": scalers,
    }


def write(path: Path, text: str, changed: list[Path]) -> None:
    if not path.exists() or path.read_text() != text:
        changed.append(path)
        path.write_text(text)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--helm", required=True, help="the helm binary")
    parser.add_argument(
        "--go", default="go", help="the go command (for the KEDA module)"
    )
    args = parser.parse_args()

    version = helm_module_version(args.go, args.helm)
    if version != HELM_VERSION:
        sys.exit(f"{args.helm} is Helm {version}, not {HELM_VERSION}")

    changed: list[Path] = []
    SCHEMAS.mkdir(exist_ok=True)
    keda = keda_dir(args.go)
    crds = keda / "config" / "crd" / "bases"
    for name in KEDA_CRDS:
        header = (
            f"# Copied by deploy/kubernetes/render.py (make deploy-check) from the Go module\n"
            f"# {KEDA_MODULE}@{KEDA_VERSION}, config/crd/bases/{name}; do not edit.\n"
        )
        write(SCHEMAS / name, header + (crds / name).read_text(), changed)
    parameters = json.dumps(keda_trigger_parameters(keda), indent=2) + "\n"
    write(SCHEMAS / TRIGGER_PARAMETERS, parameters, changed)

    RENDERED.mkdir(exist_ok=True)
    wanted = renders()
    for stale in sorted(RENDERED.glob("*.yaml")):
        if stale.name not in wanted:
            stale.unlink()
            changed.append(stale)
    digests: dict[str, dict[str, str | None]] = {}
    for name, values in wanted.items():
        text = helm_template(args.helm, values)
        write(RENDERED / name, text, changed)
        digests[name] = {
            "values": None if values is None else values.relative_to(CHART).as_posix(),
            "sha256": file_digest(RENDERED / name),
        }
    record = {
        "how": "make deploy-check (deploy/kubernetes/render.py); tests/test_manifests.py checks it",
        "helm": HELM_VERSION,
        "release": RELEASE,
        "namespace": NAMESPACE,
        "kube_version": KUBE_VERSION,
        "keda": f"{KEDA_MODULE}@{KEDA_VERSION}",
        "chart_sha256": chart_digest(),
        "rendered": digests,
    }
    write(SOURCES, json.dumps(record, indent=2) + "\n", changed)

    root = HERE.parent.parent
    if changed:
        for path in changed:
            print(f"updated: {path.relative_to(root)}", file=sys.stderr)
        print(
            "the committed manifests were out of date with the chart: review and commit them",
            file=sys.stderr,
        )
        return 1
    print(
        f"{len(wanted)} renders of {CHART.relative_to(root)} are up to date (Helm {HELM_VERSION})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
