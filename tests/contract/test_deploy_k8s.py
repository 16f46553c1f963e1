"""deploy/k8s: schema-valid for a real Kubernetes version, and consistent with what the code serves.

The manifests are built the way ``kubectl apply -k`` builds them. Where kubectl (with its bundled
kustomize) is installed, the test also checks that the small builder here gives the same objects;
elsewhere the builder alone is used. It knows exactly the kustomize features the manifests use
(resources, namespace, images, JSON 6902 patches, ``$patch: delete``) and refuses any other.
"""

from __future__ import annotations

import copy
import json
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import kubernetes_validate
import pytest
import yaml

from services.cli.serve import ALL_SERVICES, HTTP_SERVICES
from shared.settings import DEFAULT_PORTS, ServiceSettings
from tests.support.deploy import load_settings_table

REPO = Path(__file__).resolve().parents[2]
K8S = REPO / "deploy" / "k8s"
#: cnpg: the CPU variant with its PostgreSQL run by the CloudNativePG operator (an optional overlay)
VARIANTS = {"gpu": K8S, "cpu": K8S / "overlays" / "cpu", "cnpg": K8S / "overlays" / "cnpg"}
#: Custom resources: no schema ships with kubernetes-validate; test_the_cnpg_overlay_runs_postgres checks them
CRD_GROUPS = {"postgresql.cnpg.io"}
DSN = "GEONAV_ORCHESTRATOR_DATABASE_URL"  # a database, not a service of the stack
KUBERNETES_VERSION = "1.33.0"  # schemas shipped by kubernetes-validate 1.37 (offline)
VLLM = "vllm"  # the inference engine (GPU variant): not a geonav process, checked by its own tests
SUPPORTED_KUSTOMIZE_KEYS = {"apiVersion", "kind", "namespace", "resources", "images", "patches"}

Obj = dict[str, Any]
WORKLOADS = ("Deployment", "StatefulSet")  # the workers are a StatefulSet (a login per ordinal)


table = load_settings_table()


# --- a minimal kustomize ----------------------------------------------------------------------


def build(root: Path) -> list[Obj]:
    k = yaml.safe_load((root / "kustomization.yaml").read_text())
    unknown = set(k) - SUPPORTED_KUSTOMIZE_KEYS
    assert not unknown, f"{root}: kustomize features this test cannot build: {unknown}"
    objs: list[Obj] = []
    for res in k.get("resources", []):
        path = (root / res).resolve()
        objs += build(path) if path.is_dir() else [d for d in yaml.safe_load_all(path.read_text()) if d]
    for patch in k.get("patches", []):
        objs = apply_patch(objs, patch)
    if "namespace" in k:
        for o in objs:
            if o["kind"] != "Namespace":
                o["metadata"]["namespace"] = k["namespace"]
    for image in k.get("images", []):
        for o in objs:
            for c in [*pod_containers(o), *init_containers(o)]:
                name, _, _ = c["image"].partition(":")
                if name == image["name"]:
                    c["image"] = f"{image.get('newName', name)}:{image['newTag']}"
    return objs


def matches(o: Obj, target: dict[str, str]) -> bool:
    group, _, version = str(o["apiVersion"]).rpartition("/")
    return bool(
        o["kind"] == target["kind"]
        and o["metadata"]["name"] == target["name"]
        and target.get("group", group) == group
        and target.get("version", version) == version
    )


def apply_patch(objs: list[Obj], patch: dict[str, Any]) -> list[Obj]:
    body = yaml.safe_load(patch["patch"])
    if "target" in patch:
        hits = [o for o in objs if matches(o, patch["target"])]
        assert hits, f"patch target {patch['target']} matches nothing"
        for o in hits:
            for op in body:
                json_patch(o, op)
        return objs
    assert isinstance(body, dict) and body.get("$patch") == "delete", "only `$patch: delete` is supported"
    target = {"kind": body["kind"], "name": body["metadata"]["name"]}
    kept = [o for o in objs if not matches(o, target)]
    assert len(kept) == len(objs) - 1, f"delete patch for {target} matches nothing"
    return kept


def json_patch(doc: Obj, op: dict[str, Any]) -> None:
    *parents, last = [p.replace("~1", "/").replace("~0", "~") for p in op["path"].lstrip("/").split("/")]
    node: Any = doc
    for p in parents:
        node = node[int(p)] if isinstance(node, list) else node[p]
    key: Any = int(last) if isinstance(node, list) and last != "-" else last
    if op["op"] == "remove":
        del node[key]
    elif op["op"] == "replace":
        assert (key in node) if isinstance(node, dict) else key < len(node), f"nothing to replace at {op['path']}"
        node[key] = copy.deepcopy(op["value"])
    elif op["op"] == "add":
        if isinstance(node, list):
            node.insert(len(node) if key == "-" else key, copy.deepcopy(op["value"]))
        else:
            node[key] = copy.deepcopy(op["value"])
    else:
        raise AssertionError(f"unsupported JSON patch op {op['op']}")


def pod_spec(o: Obj) -> Obj | None:
    if o["kind"] in WORKLOADS:
        spec: Obj = o["spec"]["template"]["spec"]
        return spec
    return None


def pod_containers(o: Obj) -> list[Obj]:
    spec = pod_spec(o)
    return list(spec["containers"]) if spec else []


def init_containers(o: Obj) -> list[Obj]:
    spec = pod_spec(o)
    return list(spec.get("initContainers", [])) if spec else []


def key(o: Obj) -> tuple[str, str, str, str]:
    return (o["apiVersion"], o["kind"], o["metadata"].get("namespace", ""), o["metadata"]["name"])


@pytest.fixture(scope="module", params=sorted(VARIANTS))
def manifests(request: pytest.FixtureRequest) -> tuple[str, list[Obj]]:
    return request.param, build(VARIANTS[request.param])


def deployments(objs: list[Obj]) -> dict[str, Obj]:
    """The geonav processes' workloads, Deployments and the workers' StatefulSet (vLLM left out)."""
    return {o["metadata"]["name"]: o for o in objs if o["kind"] in WORKLOADS and o["metadata"]["name"] != VLLM}


def by_kind(objs: list[Obj], kind: str) -> dict[str, Obj]:
    return {o["metadata"]["name"]: o for o in objs if o["kind"] == kind}


def served(d: Obj) -> str:
    (c,) = pod_containers(d)
    argv = [*c.get("command", []), *c.get("args", [])]
    assert argv[:2] == ["geonav", "serve"] and len(argv) == 3, f"{d['metadata']['name']}: {argv}"
    return str(argv[2])


def container_env(c: Obj) -> dict[str, str]:
    """The container's variables; values from a Secret become a placeholder."""
    return {e["name"]: e.get("value", "from-a-secret") for e in c.get("env", [])}


def named_port(c: Obj, port: int | str) -> int:
    if isinstance(port, int):
        return port
    (number,) = [p["containerPort"] for p in c["ports"] if p["name"] == port]
    return int(number)


# --- tests -----------------------------------------------------------------------------------


@pytest.mark.skipif(shutil.which("kubectl") is None, reason="kubectl (with kustomize) is not installed")
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_the_builder_here_agrees_with_kustomize(variant):
    out = subprocess.run(
        ["kubectl", "kustomize", str(VARIANTS[variant])], capture_output=True, text=True, timeout=60, check=True
    ).stdout
    real = sorted((d for d in yaml.safe_load_all(out) if d), key=key)
    ours = sorted(build(VARIANTS[variant]), key=key)
    assert [key(o) for o in ours] == [key(o) for o in real]
    for a, b in zip(ours, real, strict=True):
        assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True), key(a)


def test_every_object_is_valid_for_kubernetes(manifests):
    _, objs = manifests
    for o in objs:
        if str(o["apiVersion"]).split("/")[0] in CRD_GROUPS:
            continue
        kubernetes_validate.validate(o, KUBERNETES_VERSION, strict=True)


def test_the_validator_is_strict():
    bad = {"apiVersion": "apps/v1", "kind": "Deployment", "metadata": {"name": "x"}, "spec": {"replicaz": 1}}
    with pytest.raises(kubernetes_validate.ValidationError):
        kubernetes_validate.validate(bad, KUBERNETES_VERSION, strict=True)


def test_every_process_runs_as_geonav_serve(manifests):
    _, objs = manifests
    assert sorted(served(d) for d in deployments(objs).values()) == sorted(ALL_SERVICES)
    for name, d in deployments(objs).items():
        assert served(d) == name


def probe_paths() -> set[str]:
    """The paths the service factory serves, each answering 200 on an app with nothing to wait for."""
    from fastapi.testclient import TestClient

    from shared.service import create_service_app

    app = create_service_app("probe", ServiceSettings.model_construct(), use_bus=False)
    paths = set(app.openapi()["paths"])
    client = TestClient(app)
    assert all(client.get(p).status_code == 200 for p in paths)
    return paths


def test_http_ports_and_probes_match_the_code(manifests):
    routes = probe_paths()
    assert {"/live", "/health"} <= routes
    for d in deployments(objs := manifests[1]).values():
        svc = served(d)
        if svc == "router":
            continue
        (c,) = pod_containers(d)
        env = container_env(c)
        port = int(env["GEONAV_WORKER_PORT"]) if svc == "perception-worker" else DEFAULT_PORTS[svc]
        assert [p["containerPort"] for p in c["ports"]] == [port], svc
        assert f"GEONAV_{svc.upper()}_PORT" not in env  # the default port is the contract
        assert c["readinessProbe"]["httpGet"]["path"] == "/health", svc
        assert c["livenessProbe"]["httpGet"]["path"] == "/live", svc
        for probe in ("readinessProbe", "livenessProbe", "startupProbe"):
            get = c[probe]["httpGet"]
            assert get["path"] in routes and named_port(c, get["port"]) == port, (svc, probe)
    assert objs


def test_the_router_listens_where_its_probe_and_service_look(manifests):
    _, objs = manifests
    (c,) = pod_containers(deployments(objs)["router"])
    (listen,) = json.loads(container_env(c)["GEONAV_ROUTER_LISTEN"])
    assert listen.startswith("tls/0.0.0.0:")  # mutual TLS only
    port = int(listen.rsplit(":", 1)[1])
    assert named_port(c, c["readinessProbe"]["tcpSocket"]["port"]) == port
    assert named_port(c, c["livenessProbe"]["tcpSocket"]["port"]) == port
    assert by_kind(objs, "Service")["router"]["spec"]["ports"][0]["port"] == port


def test_services_select_their_pods_and_urls_resolve(manifests):
    _, objs = manifests
    deps = deployments(objs)
    services = {n: s for n, s in by_kind(objs, "Service").items() if n != VLLM}
    # the workers', memory's and the simulator's pods (memory-pods, simulator-pods): headless
    assert set(services) == {"router", *HTTP_SERVICES, "perception-worker", "memory-pods", "simulator-pods"}
    ports = {}
    for service, s in services.items():
        name = service.removesuffix("-pods")
        labels = deps[name]["spec"]["template"]["metadata"]["labels"]
        assert s["spec"]["selector"].items() <= labels.items()
        (c,) = pod_containers(deps[name])
        (p,) = s["spec"]["ports"]
        assert named_port(c, p["targetPort"]) == p["port"]
        ports.setdefault(name, p["port"])
    for d in deps.values():
        (c,) = pod_containers(d)
        env = container_env(c)
        if served(d) != "router":
            assert env["GEONAV_ZENOH_ENDPOINT"] == f"tls/router:{ports['router']}"
        for var, value in env.items():
            if var.startswith("GEONAV_ORCHESTRATOR_") and var.endswith("_URL") and var != DSN:
                target = var.removeprefix("GEONAV_ORCHESTRATOR_").removesuffix("_URL").lower()
                assert value == f"http://{target}:{ports[target]}"


def test_every_variable_is_a_setting_the_process_reads(manifests, monkeypatch):
    _, objs = manifests
    for d in deployments(objs).values():
        svc = served(d)
        (c,) = pod_containers(d)
        env = container_env(c)
        unknown = set(env) - table.env_names(svc)
        assert not unknown, f"{svc}: no process reads {sorted(unknown)}"
        for var in list(os.environ):
            if var.startswith("GEONAV_"):
                monkeypatch.delenv(var)
        for var, value in env.items():
            monkeypatch.setenv(var, value)
        settings = table.settings_class(table.PROCESSES[svc])()
        if svc in HTTP_SERVICES:
            assert settings.host == "0.0.0.0"
        table.settings_class("BusSettings")()


def test_secrets_are_referenced_never_shipped(manifests):
    variant, objs = manifests
    assert not [o for o in objs if o["kind"] == "Secret"]
    example = yaml.safe_load((K8S / "secret.example.yaml").read_text())
    assert all(v.startswith("REPLACE-ME") for v in example["stringData"].values())
    refs = {}
    logins = {}
    for name, d in deployments(objs).items():
        for e in pod_containers(d)[0].get("env", []):
            if "secretKeyRef" in e.get("valueFrom", {}):
                ref = e["valueFrom"]["secretKeyRef"]
                if ref["name"] == CNPG_APP_SECRET:  # made by the operator, not by the user
                    assert variant == "cnpg" and ref["key"] == "uri"
                    assert e["name"] in (DSN, "GEONAV_MEMORY_DATABASE_URL", "GEONAV_SIMULATOR_DATABASE_URL")
                    refs[e["name"]] = ref
                    continue
                assert ref["name"] == example["metadata"]["name"]
                assert ref.get("optional") or ref["key"] in example["stringData"], (name, ref)
                refs[e["name"]] = ref
                if e["name"] == "GEONAV_ZENOH_PASSWORD":
                    logins[name] = ref["key"]
    assert set(refs) == {
        "GEONAV_API_TOKEN",
        "GEONAV_STACK_TOKEN",
        "GEONAV_ZENOH_PASSWORD",
        "GEONAV_REASONER_LLM_API_KEY",
        "GEONAV_ORCHESTRATOR_DATABASE_URL",
        "GEONAV_MEMORY_DATABASE_URL",
        "GEONAV_SIMULATOR_DATABASE_URL",
    }
    for required in (
        "GEONAV_API_TOKEN",
        "GEONAV_STACK_TOKEN",
        "GEONAV_ZENOH_PASSWORD",
        "GEONAV_ORCHESTRATOR_DATABASE_URL",
        "GEONAV_MEMORY_DATABASE_URL",
        "GEONAV_SIMULATOR_DATABASE_URL",
    ):
        assert refs[required]["optional"] is False
    assert refs["GEONAV_REASONER_LLM_API_KEY"]["optional"] is True


def test_gpu_workers_request_a_gpu_and_scale_on_their_own(manifests):
    variant, objs = manifests
    worker = deployments(objs)["perception-worker"]
    (c,) = pod_containers(worker)
    env = container_env(c)
    assert "replicas" not in worker["spec"]  # owned by the HorizontalPodAutoscaler
    (hpa,) = [o for o in objs if o["kind"] == "HorizontalPodAutoscaler"]
    assert hpa["spec"]["scaleTargetRef"] == {
        "apiVersion": "apps/v1",
        "kind": "StatefulSet",
        "name": "perception-worker",
    }
    from services.cli.stack_acl import K8S_WORKERS

    assert hpa["spec"]["maxReplicas"] <= K8S_WORKERS  # every ordinal the autoscaler may make has a login
    assert 1 <= hpa["spec"]["minReplicas"] < hpa["spec"]["maxReplicas"]
    if variant == "gpu":
        assert c["resources"]["requests"]["nvidia.com/gpu"] == c["resources"]["limits"]["nvidia.com/gpu"] == 1
        assert c["image"].startswith("geonav-gpu:")
        assert env["GEONAV_WORKER_BACKEND"] == "gdino_sam" and env["GEONAV_WORKER_REQUIRE_CUDA"] == "true"
        mounts = {m["mountPath"]: m for m in c["volumeMounts"]}
        for var in ("GEONAV_WORKER_GDINO_DIR", "GEONAV_WORKER_SAM_DIR"):
            assert any(env[var].startswith(p + "/") and m.get("readOnly") for p, m in mounts.items()), var
    else:
        assert "nvidia.com/gpu" not in json.dumps(objs)
        assert c["image"].startswith("geonav:") and env["GEONAV_WORKER_BACKEND"] == "classical"


def test_disruption_budgets_cover_the_scaled_deployments(manifests):
    _, objs = manifests
    deps = deployments(objs)
    pdbs = by_kind(objs, "PodDisruptionBudget")
    assert set(pdbs) == {"perception-worker", "reasoner", "orchestrator", "memory", "simulator"}
    for name, pdb in pdbs.items():
        assert (
            pdb["spec"]["selector"]["matchLabels"].items()
            <= deps[name]["spec"]["template"]["metadata"]["labels"].items()
        )
    assert deps["reasoner"]["spec"]["replicas"] > pdb_min(pdbs["reasoner"])
    # a drain takes one orchestrator (memory) replica at a time, and another is left serving
    assert pdbs["orchestrator"]["spec"]["maxUnavailable"] == 1 < deps["orchestrator"]["spec"]["replicas"]
    assert pdbs["memory"]["spec"]["maxUnavailable"] == 1 < deps["memory"]["spec"]["replicas"]
    assert pdbs["simulator"]["spec"]["maxUnavailable"] == 1 < deps["simulator"]["spec"]["replicas"]


def pdb_min(pdb: Obj) -> int:
    return int(pdb["spec"]["minAvailable"])


def test_pods_are_bounded_unprivileged_and_their_claims_exist(manifests):
    _, objs = manifests
    claims = set(by_kind(objs, "PersistentVolumeClaim"))
    dockerfile_uid = 10001  # USER in deploy/Dockerfile and deploy/Dockerfile.gpu (test_deploy_images)
    for name, d in deployments(objs).items():
        spec = pod_spec(d)
        assert spec is not None
        assert spec["enableServiceLinks"] is False, name  # <SERVICE>_PORT would collide with GEONAV_*_PORT
        assert spec["securityContext"]["runAsNonRoot"] is True
        assert spec["securityContext"]["runAsUser"] == dockerfile_uid
        (c,) = spec["containers"]
        for each in (c, *spec.get("initContainers", [])):
            assert each["securityContext"]["allowPrivilegeEscalation"] is False
            assert each["securityContext"]["readOnlyRootFilesystem"] is True
        assert {m["mountPath"] for m in c["volumeMounts"]} >= {"/tmp"}
        for part in ("requests", "limits"):
            assert {"cpu", "memory"} <= set(c["resources"][part]), (name, part)
        for v in spec["volumes"]:
            if "persistentVolumeClaim" in v:
                assert v["persistentVolumeClaim"]["claimName"] in claims, (name, v)
        env = container_env(c)
        mounts = {m["mountPath"] for m in c["volumeMounts"]}
        for var, value in env.items():
            if var.endswith(("_DB_PATH", "_DATA_DIR")):
                assert any(value == m or value.startswith(m + "/") for m in mounts), (name, var)
        if any(
            "persistentVolumeClaim" in v and v["persistentVolumeClaim"].get("readOnly") is not True
            for v in spec["volumes"]
        ):
            assert d["spec"]["strategy"]["type"] == "Recreate", f"{name}: a ReadWriteOnce claim needs Recreate"


def test_every_process_logs_in_to_the_bus_as_its_role(manifests):
    """The router runs the per-role ACL with the Secret's dictionary; each pod has its role's login."""
    from services.cli.stack_acl import DEPLOY_HEADER, K8S_USERS_FILE, k8s_config

    _, objs = manifests
    cm = next(o for o in objs if o["kind"] == "ConfigMap" and o["metadata"]["name"] == "zenoh-router")
    assert cm["data"]["router-acl.json5"] == DEPLOY_HEADER + json.dumps(k8s_config(), indent=2) + "\n"
    for name, d in deployments(objs).items():
        c = pod_containers(d)[0]
        if c["command"][-1] == "router":
            env = {e["name"]: e.get("value") for e in c["env"]}
            assert env["GEONAV_ROUTER_CONFIG_FILE"] == "/etc/geonav/zenoh/router-acl.json5"
            vols = {v["name"]: v for v in d["spec"]["template"]["spec"]["volumes"]}
            mounts = {m["name"]: m["mountPath"] for m in c["volumeMounts"]}
            assert vols["logins"]["secret"]["items"] == [{"key": "zenoh-users", "path": "zenoh-users.txt"}]
            assert f"{mounts['logins']}/zenoh-users.txt" == K8S_USERS_FILE
            continue
        if c["command"][-1] not in (
            "simulator",
            "perception",
            "memory",
            "reasoner",
            "orchestrator",
            "perception-worker",
        ):
            continue  # vLLM: not on the bus
        role = c["command"][-1]
        env = {e["name"]: e for e in c["env"]}
        if role == "perception-worker":
            continue  # its own login per ordinal: test_each_worker_pod_has_its_own_login
        assert env["GEONAV_ZENOH_USER"]["value"] == role, name
        assert env["GEONAV_ZENOH_PASSWORD"]["valueFrom"]["secretKeyRef"]["key"] == f"zenoh-{role}", name


def test_the_router_configmap_is_deploy_zenoh_router_json5(manifests):
    _, objs = manifests
    cm = by_kind(objs, "ConfigMap")["zenoh-router"]
    assert cm["data"]["router.json5"] == (REPO / "deploy" / "zenoh" / "router.json5").read_text()
    (c,) = pod_containers(deployments(objs)["router"])
    path = Path(container_env(c)["GEONAV_ROUTER_CONFIG_FILE"])
    (mount,) = [m for m in c["volumeMounts"] if m["name"] == "config"]
    assert path.parent == Path(mount["mountPath"]) and path.name in cm["data"]


def test_the_gpu_variant_serves_the_reasoner_model_through_vllm(manifests):
    variant, objs = manifests
    reasoner_env = container_env(pod_containers(deployments(objs)["reasoner"])[0])
    engines = [o for o in objs if o["metadata"]["name"] == VLLM]
    if variant != "gpu":
        assert not engines and reasoner_env["GEONAV_REASONER_BACKEND"] == "offline"
        return
    d = by_kind(objs, "Deployment")[VLLM]
    spec = pod_spec(d)
    assert spec is not None
    (c,) = spec["containers"]
    assert c["image"].startswith("vllm/vllm-openai:v") and "latest" not in c["image"]
    args = dict(a.removeprefix("--").split("=", 1) for a in c["args"])
    env = container_env(c)
    assert env["HF_HUB_OFFLINE"] == "1" and env["TRANSFORMERS_OFFLINE"] == "1"  # no download at start
    assert c["resources"]["requests"]["nvidia.com/gpu"] == c["resources"]["limits"]["nvidia.com/gpu"] == 1
    assert {"cpu", "memory"} <= set(c["resources"]["requests"]) and {"cpu", "memory"} <= set(c["resources"]["limits"])
    port = int(args["port"])
    for probe in ("startupProbe", "readinessProbe", "livenessProbe"):
        get = c[probe]["httpGet"]
        assert get["path"] == "/health" and named_port(c, get["port"]) == port, probe
    # the weights: a read-only mount of a claim that exists
    mounts = {m["mountPath"]: m for m in c["volumeMounts"]}
    weights = mounts[args["model"]]
    assert weights.get("readOnly") is True
    (vol,) = [v for v in spec["volumes"] if v["name"] == weights["name"]]
    assert vol["persistentVolumeClaim"]["claimName"] in by_kind(objs, "PersistentVolumeClaim")
    assert "/dev/shm" in mounts and "/tmp" in mounts and env["HOME"].startswith("/tmp")
    assert spec["securityContext"]["runAsNonRoot"] is True and c["securityContext"]["allowPrivilegeEscalation"] is False
    assert d["spec"]["strategy"]["type"] == "Recreate"
    assert json.loads(args["limit-mm-per-prompt"])["image"] >= 2  # the SCM PNG and the camera JPEG
    # its Service, and the reasoner's llm backend pointed at it by settings
    svc = by_kind(objs, "Service")[VLLM]
    assert svc["spec"]["selector"].items() <= d["spec"]["template"]["metadata"]["labels"].items()
    (p,) = svc["spec"]["ports"]
    assert named_port(c, p["targetPort"]) == port == p["port"]
    assert reasoner_env["GEONAV_REASONER_BACKEND"] == "llm"
    assert reasoner_env["GEONAV_REASONER_LLM_BASE_URL"] == f"http://{VLLM}:{p['port']}/v1"
    assert reasoner_env["GEONAV_REASONER_LLM_MODEL"] == args["served-model-name"]


def test_every_bus_process_speaks_mutual_tls_with_only_its_own_key(manifests):
    """Each pod mounts read-only, of the Secret geonav-tls, the stack CA and its own key and
    certificate (the names `geonav secrets` writes); the router listens with them and requires one."""
    from services.cli.stack_acl import DEPLOY_TLS, TLS_DIR, k8s_config

    _, objs = manifests
    assert k8s_config()["transport"]["link"]["tls"] == DEPLOY_TLS and DEPLOY_TLS["enable_mtls"] is True
    for name, d in deployments(objs).items():
        if name == "perception-worker":
            continue  # its own login per ordinal: test_each_worker_pod_has_its_own_login
        spec = pod_spec(d)
        assert spec is not None
        (c,) = spec["containers"]
        (mount,) = [m for m in c["volumeMounts"] if m["name"] == "tls"]
        assert mount["mountPath"] == TLS_DIR and mount["readOnly"] is True
        (vol,) = [v for v in spec["volumes"] if v["name"] == "tls"]
        assert vol["secret"]["secretName"] == "geonav-tls"
        items = {i["path"]: i["key"] for i in vol["secret"]["items"]}
        assert items == {"ca.pem": "ca.pem", "tls.crt": f"{name}.pem", "tls.key": f"{name}.key"}, name
        if name != "router":
            env = container_env(c)
            assert (env["GEONAV_ZENOH_TLS_ROOT_CA"], env["GEONAV_ZENOH_TLS_CERTIFICATE"]) == (
                f"{TLS_DIR}/ca.pem",
                f"{TLS_DIR}/tls.crt",
            )
            assert env["GEONAV_ZENOH_TLS_PRIVATE_KEY"] == f"{TLS_DIR}/tls.key"


def test_each_worker_pod_has_its_own_login(manifests):
    """StatefulSet pod perception-worker-<i> is worker perception-worker-<i>, logs in as
    worker-perception-worker-<i> with the password and certificate its init container copied, and
    the router's ACL lets that login answer only its own job key."""
    from services.cli.stack_acl import K8S_WORKERS, k8s_config, k8s_worker_ids, worker_user
    from shared import topics

    _, objs = manifests
    sts = by_kind(objs, "StatefulSet")["perception-worker"]
    assert sts["spec"]["serviceName"] == "perception-worker"
    assert by_kind(objs, "Service")["perception-worker"]["spec"]["clusterIP"] == "None"
    spec = pod_spec(sts)
    assert spec is not None
    (c,) = spec["containers"]
    (init,) = spec["initContainers"]
    env = {e["name"]: e for e in c["env"]}
    assert env["GEONAV_WORKER_WORKER_ID"]["valueFrom"] == {"fieldRef": {"fieldPath": "metadata.name"}}
    assert env["GEONAV_ZENOH_USER"]["value"] == "worker-$(GEONAV_WORKER_WORKER_ID)"
    assert "GEONAV_ZENOH_PASSWORD" not in env
    own = {m["name"]: m for m in c["volumeMounts"]}
    assert own["login"]["readOnly"] is True and "all-logins" not in own  # never every ordinal's secrets
    for var in ("GEONAV_ZENOH_PASSWORD_FILE", "GEONAV_ZENOH_TLS_CERTIFICATE", "GEONAV_ZENOH_TLS_PRIVATE_KEY"):
        assert env[var]["value"].startswith(own["login"]["mountPath"] + "/"), var
    vols = {v["name"]: v for v in spec["volumes"]}
    assert vols["all-logins"]["secret"]["secretName"] == "geonav-worker-logins"
    assert vols["login"]["emptyDir"]["medium"] == "Memory"
    assert {m["name"] for m in init["volumeMounts"]} == {"all-logins", "login"}
    script = init["command"][-1]
    for name in ("$POD_NAME.password", "$POD_NAME.pem", "$POD_NAME.key", "ca.pem"):
        assert name in script  # the files geonav secrets writes into worker-logins/
    # the ACL: one login per ordinal, each answering only its own job key
    acl = k8s_config()["access_control"]
    ids = k8s_worker_ids()
    assert len(ids) == K8S_WORKERS and ids[0] == "perception-worker-0"
    users = {u for s in acl["subjects"] for u in s["usernames"]}
    assert "perception-worker" not in users and {worker_user(w) for w in ids} <= users
    rules = {r["id"]: r for r in acl["rules"]}
    for wid in ids:
        (policy,) = [p for p in acl["policies"] if p["id"] == worker_user(wid)]
        keys = [k for rid in policy["rules"] if "reply" in rules[rid]["messages"] for k in rules[rid]["key_exprs"]]
        assert keys == [topics.worker_job(wid)]


# --- orchestrator replicas on PostgreSQL (issue 21) ------------------------------------------------

CNPG_APP_SECRET = "geonav-postgres-app"  # the Secret CloudNativePG makes for Cluster geonav-postgres


def test_orchestrator_replicas_share_one_database_under_their_pod_names(manifests):
    """N replicas of a StatefulSet: each pod's name is its owner name in the leases (stable across
    its restarts, distinct between replicas), the DSN comes from a Secret, and nothing is SQLite."""
    _, objs = manifests
    sts = deployments(objs)["orchestrator"]
    assert sts["kind"] == "StatefulSet" and sts["spec"]["replicas"] >= 2
    assert sts["spec"]["podManagementPolicy"] == "Parallel"
    spec = pod_spec(sts)
    assert spec is not None
    (c,) = spec["containers"]
    env = {e["name"]: e for e in c["env"]}
    assert env["GEONAV_ORCHESTRATOR_OWNER_ID"]["valueFrom"] == {"fieldRef": {"fieldPath": "metadata.name"}}
    ref = env["GEONAV_ORCHESTRATOR_DATABASE_URL"]["valueFrom"]["secretKeyRef"]
    assert ref["optional"] is False
    assert "GEONAV_ORCHESTRATOR_DB_PATH" not in env  # a SQLite file is one process's, never shared
    assert not [v for v in spec["volumes"] if "persistentVolumeClaim" in v]
    assert "orchestrator-state" not in by_kind(objs, "PersistentVolumeClaim")
    lease = float(env["GEONAV_ORCHESTRATOR_LEASE_S"]["value"])
    # a replica is unready (and gets no requests) well before another would take its runs over
    probe = c["readinessProbe"]
    assert probe["httpGet"]["path"] == "/health" and probe["periodSeconds"] * probe["failureThreshold"] <= lease
    (spread,) = spec["topologySpreadConstraints"]
    assert spread["labelSelector"]["matchLabels"].items() <= sts["spec"]["template"]["metadata"]["labels"].items()
    svc = by_kind(objs, "Service")["orchestrator"]
    assert svc["spec"].get("type", "ClusterIP") == "ClusterIP"  # any replica answers any request


def test_memory_replicas_share_one_log_and_each_advertises_its_pod_address(manifests):
    """Memory as the orchestrator: a StatefulSet whose pod name is the lease owner, the DSN from a
    Secret, no SQLite; and each replica's advertised URL is its own address in the headless
    Service, where the others forward the HTTP asks for its episodes (services/memory/forward.py)."""
    variant, objs = manifests
    sts = deployments(objs)["memory"]
    assert sts["kind"] == "StatefulSet" and sts["spec"]["replicas"] >= 2
    spec = pod_spec(sts)
    assert spec is not None
    (c,) = spec["containers"]
    env = {e["name"]: e for e in c["env"]}
    names = [e["name"] for e in c["env"]]
    assert env["GEONAV_MEMORY_OWNER_ID"]["valueFrom"] == {"fieldRef": {"fieldPath": "metadata.name"}}
    ref = env["GEONAV_MEMORY_DATABASE_URL"]["valueFrom"]["secretKeyRef"]
    assert ref["optional"] is False
    if variant == "cnpg":
        assert ref == {"name": CNPG_APP_SECRET, "key": "uri", "optional": False}
    assert "GEONAV_MEMORY_DB_PATH" not in env and "memory-state" not in by_kind(objs, "PersistentVolumeClaim")
    assert not [v for v in spec["volumes"] if "persistentVolumeClaim" in v]
    # $(VAR) is expanded only from variables listed before it
    assert names.index("GEONAV_MEMORY_OWNER_ID") < names.index("GEONAV_MEMORY_ADVERTISE_URL")
    headless = by_kind(objs, "Service")[sts["spec"]["serviceName"]]
    assert headless["spec"]["clusterIP"] == "None"
    assert headless["spec"]["selector"].items() <= sts["spec"]["template"]["metadata"]["labels"].items()
    (port,) = headless["spec"]["ports"]
    namespace = sts["metadata"]["namespace"]
    url = f"http://$(GEONAV_MEMORY_OWNER_ID).{sts['spec']['serviceName']}.{namespace}.svc:{port['port']}"
    assert env["GEONAV_MEMORY_ADVERTISE_URL"]["value"] == url
    lease = float(env["GEONAV_MEMORY_LEASE_S"]["value"])
    probe = c["readinessProbe"]
    assert probe["periodSeconds"] * probe["failureThreshold"] <= lease


def test_simulator_replicas_share_memorys_database_and_each_advertises_its_pod_address(manifests):
    """The simulator as memory: a StatefulSet whose pod name is the lease owner, the DSN from the
    same Secret key as memory's (its tables are sim_*), each replica's advertised URL its own address
    in the headless Service (services/simulator/forward.py), and each replica's world on a claim of
    its own (no claim two pods would share)."""
    variant, objs = manifests
    sts = deployments(objs)["simulator"]
    assert sts["kind"] == "StatefulSet" and sts["spec"]["replicas"] >= 2
    spec = pod_spec(sts)
    assert spec is not None
    (c,) = spec["containers"]
    env = {e["name"]: e for e in c["env"]}
    names = [e["name"] for e in c["env"]]
    assert env["GEONAV_SIMULATOR_OWNER_ID"]["valueFrom"] == {"fieldRef": {"fieldPath": "metadata.name"}}
    ref = env["GEONAV_SIMULATOR_DATABASE_URL"]["valueFrom"]["secretKeyRef"]
    memory_env = {e["name"]: e for e in pod_containers(deployments(objs)["memory"])[0]["env"]}
    assert ref == memory_env["GEONAV_MEMORY_DATABASE_URL"]["valueFrom"]["secretKeyRef"]  # one database
    assert ref["optional"] is False
    if variant == "cnpg":
        assert ref == {"name": CNPG_APP_SECRET, "key": "uri", "optional": False}
    assert not [v for v in spec["volumes"] if "persistentVolumeClaim" in v]
    assert "simulator-data" not in by_kind(objs, "PersistentVolumeClaim")
    (claim,) = sts["spec"]["volumeClaimTemplates"]
    assert claim["spec"]["accessModes"] == ["ReadWriteOnce"]
    data = {m["name"]: m["mountPath"] for m in c["volumeMounts"]}[claim["metadata"]["name"]]
    assert container_env(c)["GEONAV_SIMULATOR_DATA_DIR"] == data
    # $(VAR) is expanded only from variables listed before it
    assert names.index("GEONAV_SIMULATOR_OWNER_ID") < names.index("GEONAV_SIMULATOR_ADVERTISE_URL")
    headless = by_kind(objs, "Service")[sts["spec"]["serviceName"]]
    assert headless["spec"]["clusterIP"] == "None" and headless["spec"]["publishNotReadyAddresses"] is True
    assert headless["spec"]["selector"].items() <= sts["spec"]["template"]["metadata"]["labels"].items()
    (port,) = headless["spec"]["ports"]
    assert named_port(c, port["targetPort"]) == DEFAULT_PORTS["simulator"]
    namespace = sts["metadata"]["namespace"]
    url = f"http://$(GEONAV_SIMULATOR_OWNER_ID).{sts['spec']['serviceName']}.{namespace}.svc:{port['port']}"
    assert env["GEONAV_SIMULATOR_ADVERTISE_URL"]["value"] == url
    lease = float(env["GEONAV_SIMULATOR_LEASE_S"]["value"])
    probe = c["readinessProbe"]
    assert probe["periodSeconds"] * probe["failureThreshold"] <= lease


def test_orchestrator_health_names_the_store(manifests):
    """What the readiness probe reads: the app registers the store's check beside the bus's."""
    import inspect

    from services.orchestrator import app

    assert 'health.add("store", StoreReadiness(store))' in inspect.getsource(app)


def test_the_cnpg_overlay_runs_postgres_and_points_the_replicas_at_it(manifests):
    variant, objs = manifests
    clusters = [o for o in objs if o["kind"] == "Cluster"]
    if variant != "cnpg":
        assert not clusters  # the other variants take an external DSN from geonav-secrets
        return
    (cluster,) = clusters
    assert cluster["apiVersion"] == "postgresql.cnpg.io/v1"
    assert f"{cluster['metadata']['name']}-app" == CNPG_APP_SECRET
    assert cluster["metadata"]["namespace"] == "geonav"
    spec = cluster["spec"]
    allowed = {"instances", "imageName", "primaryUpdateStrategy", "enablePDB", "bootstrap", "storage", "resources"}
    assert set(spec) <= allowed, set(spec) - allowed  # fields of the CloudNativePG 1.27 Cluster spec
    assert spec["instances"] >= 3 and spec["enablePDB"] is True  # a primary and two replicas to fail over to
    image, _, tag = spec["imageName"].rpartition(":")
    assert image == "ghcr.io/cloudnative-pg/postgresql" and tag[0].isdigit() and "latest" not in tag
    assert spec["storage"]["size"].endswith("Gi")
    assert set(spec["bootstrap"]) == {"initdb"} and spec["bootstrap"]["initdb"]["database"] == "geonav"
    (c,) = pod_containers(deployments(objs)["orchestrator"])
    env = {e["name"]: e for e in c["env"]}
    assert env["GEONAV_ORCHESTRATOR_DATABASE_URL"]["valueFrom"]["secretKeyRef"] == {
        "name": CNPG_APP_SECRET,
        "key": "uri",
        "optional": False,
    }
