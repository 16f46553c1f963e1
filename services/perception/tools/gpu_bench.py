"""``make gpu-bench``: real-size Grounding DINO (Swin-T) + SAM (ViT-B) with random weights on CUDA.

Latency does not depend on the weights, so the architectures are built from their default
configs, saved and loaded through the worker's own loading code. Printed: model frames/s at batch
1, 4, 8 and 16 in fp16 and fp32 (Grounding DINO forward, SAM image encoder, SAM box decoding for
``--boxes`` boxes per frame), and the end-to-end worker throughput (job parse, pre-processing,
both models, masks → world polygons, batch serialisation) in fp16. Without CUDA it says so and
exits 0. ``--cpu-smoke`` runs the same code with tiny configs on the CPU (a check of the script).
Then (not with ``--cpu-smoke``) the reasoner's hf backend: ``services.reasoner.tools.hf_gpu_bench``.

    .venv/bin/python -m services.perception.tools.gpu_bench [--quick] [--json PATH]
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np


def _transformers() -> Any:
    """transformers as an untyped module: its own annotations do not survive mypy --strict."""
    return importlib.import_module("transformers")


os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")

LABELS = ("car", "van", "building", "parking lot", "road", "grass", "tree")
BATCHES = (1, 4, 8, 16)


def _vocab(n: int) -> list[str]:
    from services.perception.tools.tiny_models import vocabulary

    base = vocabulary()
    return base + [f"[unused{i}]" for i in range(n - len(base))]


def save_full_size(out: Path) -> tuple[Path, Path]:
    """Default-config Grounding DINO (Swin-T + BERT-base) and SAM (ViT-B), random weights."""
    tf = _transformers()

    gd, sam = out / "gdino", out / "sam"
    gd.mkdir(parents=True)
    config = tf.GroundingDinoConfig()
    vocab_path = gd / "vocab.txt"
    vocab_path.write_text("\n".join(_vocab(config.text_config.vocab_size)) + "\n")
    tokenizer = tf.BertTokenizerFast(vocab=str(vocab_path), do_lower_case=True)
    tf.GroundingDinoForObjectDetection(config).save_pretrained(gd)
    tf.GroundingDinoProcessor(image_processor=tf.GroundingDinoImageProcessorPil(), tokenizer=tokenizer).save_pretrained(
        gd
    )
    tf.SamModel(tf.SamConfig()).save_pretrained(sam)
    tf.SamProcessor(image_processor=tf.SamImageProcessorPil()).save_pretrained(sam)
    return gd, sam


def save_tiny(out: Path) -> tuple[Path, Path]:
    from services.perception.tools.tiny_models import save_tiny_gdino, save_tiny_sam

    return save_tiny_gdino(out / "gdino"), save_tiny_sam(out / "sam")


def _time(fn: Callable[[], Any], sync: Callable[[], None], *, warmup: int, min_iters: int, min_s: float) -> float:
    """Median seconds per call."""
    for _ in range(warmup):
        fn()
    sync()
    times: list[float] = []
    started = time.perf_counter()
    while len(times) < min_iters or time.perf_counter() - started < min_s:
        t = time.perf_counter()
        fn()
        sync()
        times.append(time.perf_counter() - t)
        if len(times) >= 50:
            break
    return statistics.median(times)


def _iterations(quick: bool, device: str, *, models: bool) -> tuple[int, int, float]:
    """Warm-up calls, minimum timed calls, minimum timed seconds.

    A quick run on the CPU is the smoke check of the script itself (tiny random models): one call
    of each path proves the code runs, and anything more only costs the test suite time."""
    if quick and device == "cpu":
        return 0, 1, 0.0
    if quick:
        return 1, 2, 0.5
    return (2, 5, 2.0) if models else (1, 4, 2.0)


def _frames(n: int, size: int = 512) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    return [rng.integers(0, 255, (size, size, 3), dtype=np.uint8) for _ in range(n)]


def bench_models(detector: Any, device: str, batches: tuple[int, ...], boxes: int, quick: bool) -> list[dict[str, Any]]:
    """Per-model frames/s at each batch size, for the detector's current dtype."""
    import torch
    from PIL import Image

    sync = torch.cuda.synchronize if device == "cuda" else (lambda: None)
    dtype = detector._dtype
    gd, sam = detector.gdino, detector.sam
    prompt = detector.prompt(LABELS)
    rows = []
    for b in batches:
        images = [Image.fromarray(f) for f in _frames(b)]
        pix = gd.image_processor(images=images, return_tensors="pt")
        pv = pix["pixel_values"].to(device, dtype)
        pm = pix["pixel_mask"].to(device)
        text = {k: v.expand(b, -1) for k, v in prompt.encoding.items()}
        spix = sam.image_processor(images=images, return_tensors="pt")["pixel_values"].to(device, dtype)
        box = torch.tensor([[[100.0, 100.0, 180.0, 140.0]] * boxes], dtype=dtype, device=device)
        with torch.inference_mode():
            emb = sam.model.get_image_embeddings(spix[:1])

            def run_gd(pv: Any = pv, pm: Any = pm, text: Any = text) -> None:
                gd.model(pixel_values=pv, pixel_mask=pm, **text)

            def run_enc(spix: Any = spix) -> None:
                sam.model.get_image_embeddings(spix)

            def run_dec(b: int = b, emb: Any = emb, box: Any = box) -> None:
                for _ in range(b):
                    sam.model(image_embeddings=emb, input_boxes=box, multimask_output=True)

            warm, iters, secs = _iterations(quick, device, models=True)
            t_gd, t_enc, t_dec = (
                _time(fn, sync, warmup=warm, min_iters=iters, min_s=secs) for fn in (run_gd, run_enc, run_dec)
            )
        total = t_gd + t_enc + t_dec
        rows.append(
            {
                "batch": b,
                "dtype": str(dtype).replace("torch.", ""),
                "gdino_fps": round(b / t_gd, 2),
                "sam_encoder_fps": round(b / t_enc, 2),
                "sam_decoder_fps": round(b / t_dec, 2),
                "models_fps": round(b / total, 2),
                "gdino_input": list(pv.shape[-2:]),
            }
        )
        _say(
            f"  batch {b:>2} {rows[-1]['dtype']}: gdino {rows[-1]['gdino_fps']:>8} fps | sam enc "
            f"{rows[-1]['sam_encoder_fps']:>8} fps | sam dec ({boxes} boxes) {rows[-1]['sam_decoder_fps']:>8} fps "
            f"| both {rows[-1]['models_fps']:>8} fps",
            flush=True,
        )
        if device == "cuda":
            torch.cuda.empty_cache()
    return rows


def bench_worker(detector: Any, backend: str, batches: tuple[int, ...], quick: bool) -> list[dict[str, Any]]:
    """End-to-end worker path: parse the job payloads, detect the batch, serialise the batches."""
    from services.perception.jobs import batch_for, parse_job
    from shared.frames import encode_frame, pack_observation
    from shared.schemas.detection import DetectJob
    from shared.schemas.observation import Envelope, FrameEncoding, ObservationHeader

    rows = []
    for b in batches:
        jobs = []
        for i, frame in enumerate(_frames(b)):
            h = ObservationHeader(
                episode_id="bench", step=i, pose=(0.0, 0.0, 50.0, 0.0), ground_level=0.0, image_size=512
            )
            payload = pack_observation(h, encode_frame(frame, FrameEncoding.RAW))
            att = DetectJob(envelope=Envelope(episode_id="bench", step=i), labels=list(LABELS)).to_bytes()
            jobs.append((payload, att))
        detections: list[int] = []

        def run(jobs: list[tuple[bytes, bytes]] = jobs, detections: list[int] = detections) -> None:
            parsed = [parse_job(p, a, need_labels=True) for p, a in jobs]
            out = detector.detect([j.frame for j in parsed], [j.header for j in parsed], list(LABELS))
            detections.append(sum(len(d) for d in out))
            for j, dets in zip(parsed, out, strict=True):
                batch = batch_for(j.header, backend=backend)
                batch.detections = dets
                batch.to_bytes()

        import torch

        sync = torch.cuda.synchronize if detector.device == "cuda" else (lambda: None)
        warm, iters, secs = _iterations(quick, detector.device, models=False)
        t = _time(run, sync, warmup=warm, min_iters=iters, min_s=secs)
        rows.append({"batch": b, "worker_fps": round(b / t, 2), "detections_per_frame": round(detections[-1] / b, 1)})
        _say(
            f"  worker batch {b:>2}: {rows[-1]['worker_fps']:>8} frames/s "
            f"({rows[-1]['detections_per_frame']} detections/frame)",
            flush=True,
        )
    return rows


def _say(*parts: object, flush: bool = True) -> None:
    """Progress and results go to stdout: this is a command-line tool."""
    sys.stdout.write(" ".join(str(p) for p in parts) + "\n")
    if flush:
        sys.stdout.flush()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="gpu_bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer iterations")
    parser.add_argument("--cpu-smoke", action="store_true", help="tiny configs on the CPU (checks the script)")
    parser.add_argument("--boxes", type=int, default=20, help="boxes per frame for the SAM decoder (default 20)")
    parser.add_argument("--json", type=Path, help="also write the figures to this file")
    args = parser.parse_args(argv)

    import torch

    from services.perception.backends.gdino_sam import GroundingDinoSam
    from shared.settings import PerceptionWorkerSettings

    if not args.cpu_smoke and not torch.cuda.is_available():
        _say("gpu-bench: no CUDA device here (torch sees none); run it on a GPU machine. Nothing measured.")
        return _reasoner(args)
    device = "cpu" if args.cpu_smoke else "cuda"
    batches = ((1,) if args.quick else (1, 2)) if args.cpu_smoke else BATCHES
    started = time.perf_counter()
    report: dict[str, Any] = {
        "device": torch.cuda.get_device_name(0) if device == "cuda" else "cpu",
        "torch": torch.__version__,
    }
    _say(f"gpu-bench on {report['device']} (torch {torch.__version__})", flush=True)
    with tempfile.TemporaryDirectory(prefix="geonav-gpu-bench-") as tmp:
        torch.manual_seed(0)
        gd_dir, sam_dir = (save_tiny if args.cpu_smoke else save_full_size)(Path(tmp))
        settings = PerceptionWorkerSettings(backend="gdino_sam", gdino_dir=gd_dir, sam_dir=sam_dir, device=device)
        detector = GroundingDinoSam(settings)
        n_gd = sum(p.numel() for p in detector.gdino.model.parameters())
        n_sam = sum(p.numel() for p in detector.sam.model.parameters())
        report["params"] = {"gdino": n_gd, "sam": n_sam}
        _say(f"Grounding DINO {n_gd / 1e6:.1f} M parameters, SAM {n_sam / 1e6:.1f} M (random weights)", flush=True)
        _say("models (fp32, CPU smoke):" if args.cpu_smoke else "models on CUDA, fp16:", flush=True)
        rows = bench_models(detector, device, batches, args.boxes, args.quick)
        detector.warmup()
        _say("end-to-end worker path:" if args.cpu_smoke else "end-to-end worker path (fp16):", flush=True)
        report["worker"] = bench_worker(detector, "gdino_sam", batches, args.quick)
        if device == "cuda":  # the same models in fp32
            detector.gdino.model.float()
            detector.sam.model.float()
            detector._dtype = torch.float32
        if device == "cuda":
            _say("models on CUDA, fp32:", flush=True)
            rows += bench_models(detector, device, batches, args.boxes, args.quick)
        report["models"] = rows
    report["wall_s"] = round(time.perf_counter() - started, 1)
    _say(f"gpu-bench done in {report['wall_s']} s", flush=True)
    if args.json:
        args.json.write_text(json.dumps(report, indent=2))
    return 0 if args.cpu_smoke else _reasoner(args)


def _reasoner(args: argparse.Namespace) -> int:
    """The reasoner's hf backend on the same machine (services.reasoner.tools.hf_gpu_bench)."""
    from services.reasoner.tools import hf_gpu_bench

    argv = ["--quick"] if args.quick else []
    if args.json:
        argv += ["--json", str(args.json.with_name(f"{args.json.stem}-reasoner.json"))]
    return hf_gpu_bench.main(argv)


if __name__ == "__main__":
    sys.exit(main())
