#!/usr/bin/env python3
"""Structural check of deploy/k8s (no cluster here): the sweep's Indexed Job, its merge Job and
their shared volume agree with each other.

  python3 tests/deploy/k8s_manifests_test.py [REPO_ROOT]

Checks: every document has apiVersion, kind, metadata.name; the shards Job is an Indexed Job with
completions == parallelism == N, passes JOB_COMPLETION_INDEX (declared from the Pod's
completion-index annotation) into `--shard $(JOB_COMPLETION_INDEX)/N` and into its --out under
the volume; the merge Job runs `experiment merge OUT` over exactly the N shard dirs 0..N-1; both
use the project's image (`docker build -t notereach .`), restartPolicy Never, and mount the same
ReadWriteMany PersistentVolumeClaim defined in pvc.yaml at the same path.
Prints one line per failed check, then "K passed, F failed"; exits 1 if any failed."""
import os
import re
import sys

import yaml

root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "..")
k8s = os.path.join(root, "deploy", "k8s")
passed, failed = 0, 0


def check(cond, what):
    global passed, failed
    if cond:
        passed += 1
    else:
        failed += 1
        print("FAIL:", what)
    return cond


def load(name):
    with open(os.path.join(k8s, name)) as f:
        docs = [d for d in yaml.safe_load_all(f) if d is not None]
    for d in docs:
        for field in ("apiVersion", "kind"):
            check(field in d, f"{name}: {field} missing")
        check(bool(d.get("metadata", {}).get("name")), f"{name}: metadata.name missing")
    return docs


def one(name, kind):
    docs = [d for d in load(name) if d.get("kind") == kind]
    check(len(docs) == 1, f"{name}: expected one {kind}, found {len(docs)}")
    return docs[0] if docs else {}


pvc = one("pvc.yaml", "PersistentVolumeClaim")
shards = one("shards-job.yaml", "Job")
merge = one("merge-job.yaml", "Job")

check(pvc.get("apiVersion") == "v1", "pvc.yaml: apiVersion v1")
check(pvc.get("spec", {}).get("accessModes") == ["ReadWriteMany"], "pvc.yaml: accessModes [ReadWriteMany]")
check("storage" in pvc.get("spec", {}).get("resources", {}).get("requests", {}), "pvc.yaml: storage request")
claim = pvc.get("metadata", {}).get("name")

# The image the README and the Dockerfile name: `docker build -t notereach .`.
with open(os.path.join(root, "Dockerfile")) as f:
    m = re.search(r"docker build -t (\S+) \.", f.read())
check(m is not None, "Dockerfile: documents `docker build -t NAME .`")
image_name = m.group(1) if m else "notereach"


def pod(job, name):
    check(job.get("apiVersion") == "batch/v1", f"{name}: apiVersion batch/v1")
    spec = job.get("spec", {}).get("template", {}).get("spec", {})
    check(spec.get("restartPolicy") in ("Never", "OnFailure"), f"{name}: restartPolicy Never/OnFailure")
    containers = spec.get("containers", [])
    check(len(containers) == 1, f"{name}: one container")
    c = containers[0] if containers else {}
    image = c.get("image", "")
    check(image.split(":")[0].split("/")[-1] == image_name, f"{name}: image {image!r} is not the project's {image_name!r}")
    vols = {v.get("name"): v.get("persistentVolumeClaim", {}).get("claimName") for v in spec.get("volumes", [])}
    mounts = {m.get("name"): m.get("mountPath") for m in c.get("volumeMounts", [])}
    pvc_vols = [v for v, cl in vols.items() if cl == claim]
    check(len(pvc_vols) == 1, f"{name}: one volume from PVC {claim!r} (has {vols})")
    mount = mounts.get(pvc_vols[0]) if pvc_vols else None
    check(mount is not None, f"{name}: the PVC volume is mounted")
    argv = list(c.get("command", [])) + [str(a) for a in c.get("args", [])]
    check(argv[:1] == ["notereach"] and len(argv) > 2 and argv[1] == "experiment", f"{name}: runs `notereach experiment ...` (got {argv[:3]})")
    return c, argv, image, mount


sc, sargv, simage, smount = pod(shards, "shards-job.yaml")
mc, margv, mimage, mmount = pod(merge, "merge-job.yaml")

spec = shards.get("spec", {})
check(spec.get("completionMode") == "Indexed", "shards-job.yaml: completionMode Indexed")
n = spec.get("completions")
check(isinstance(n, int) and n >= 1, "shards-job.yaml: completions is a positive integer")
check(spec.get("parallelism") == n, f"shards-job.yaml: parallelism {spec.get('parallelism')} != completions {n}")
env = {e.get("name"): e for e in sc.get("env", [])}
idx = env.get("JOB_COMPLETION_INDEX", {})
check(idx.get("valueFrom", {}).get("fieldRef", {}).get("fieldPath")
      == "metadata.annotations['batch.kubernetes.io/job-completion-index']",
      "shards-job.yaml: JOB_COMPLETION_INDEX declared from the completion-index annotation")


def opt(argv, flag):
    return argv[argv.index(flag) + 1] if flag in argv and argv.index(flag) + 1 < len(argv) else None


check(opt(sargv, "--shard") == f"$(JOB_COMPLETION_INDEX)/{n}", f"shards-job.yaml: --shard is {opt(sargv, '--shard')!r}, not $(JOB_COMPLETION_INDEX)/{n}")
out = opt(sargv, "--out") or ""
check(out == f"{smount}/shards/$(JOB_COMPLETION_INDEX)", f"shards-job.yaml: --out {out!r} is not {smount}/shards/$(JOB_COMPLETION_INDEX)")

check(margv[1:3] == ["experiment", "merge"], "merge-job.yaml: runs `notereach experiment merge`")
merge_out, merge_shards = (margv[3], margv[4:]) if len(margv) > 4 else ("", [])
check(merge_out == mmount, f"merge-job.yaml: writes into the volume's root {mmount!r} (got {merge_out!r})")
expected = [f"{mmount}/shards/{i}" for i in range(n if isinstance(n, int) else 0)]
check(merge_shards == expected, f"merge-job.yaml: shard dirs {merge_shards} != the {n} of shards-job.yaml {expected}")
check(merge.get("spec", {}).get("completionMode", "NonIndexed") != "Indexed", "merge-job.yaml: one Pod, not Indexed")
check(merge.get("spec", {}).get("completions", 1) == 1, "merge-job.yaml: completions 1")
check(simage == mimage, f"the two Jobs use one image ({simage!r} vs {mimage!r})")
check(smount == mmount, f"the two Jobs mount the volume at one path ({smount!r} vs {mmount!r})")

print(f"{passed} passed, {failed} failed")
sys.exit(1 if failed else 0)
