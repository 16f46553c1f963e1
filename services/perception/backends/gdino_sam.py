"""``gdino_sam``: Grounding DINO boxes for the episode's labels, SAM masks from those boxes.

The caption is the labels joined GroundingDINO-style (``"dark red car . parking lot ."``). Each box
gets the label whose tokens score highest (token spans come from the tokenizer's offsets, so a
label is never confused with a neighbour's sub-word); a box is kept when that score reaches the box
threshold (0.20) and the text threshold (0.25), and dropped when a side is ≥ 50 m or its area is
≥ 3000 m² at the frame's scale (px/m = N/(2h)), as the reference does. SAM then segments every kept
box (best of its three masks by predicted IoU); the mask goes through the shared blob description
and projection. CUDA runs in fp16, CPU in fp32; frames are batched per image size.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from services.perception.backends.hf_models import check_model_dir, load_grounding_dino, load_sam
from services.perception.blobs import blob_from_mask
from services.perception.colors import grey_world_gains
from services.perception.detector import DETECTORS, Detector, RGBImage
from services.perception.phrases import phrase_class
from services.perception.projection import FrameGeometry, to_detection
from shared.errors import ConfigError, InvalidInput
from shared.schemas.detection import Detection
from shared.schemas.observation import ObservationHeader
from shared.settings import PerceptionWorkerSettings

log = logging.getLogger("geonav.perception.gdino_sam")

NMS_IOU = 0.8  # same-label boxes overlapping more than this are one object
SAM_BOX_CHUNK = 64  # boxes per mask-decoder call (bounds memory)


@dataclass(frozen=True)
class TextPrompt:
    """The tokenized caption and, per label, which token positions belong to it."""

    labels: tuple[str, ...]
    encoding: dict[str, Any]  # input_ids, token_type_ids, attention_mask (1×T tensors)
    token_labels: NDArray[np.bool_]  # L×T


@dataclass(frozen=True)
class Boxes:
    xyxy: NDArray[np.float64]  # K×4 pixels
    scores: NDArray[np.float64]  # K
    label_idx: NDArray[np.int64]  # K


def resolve_device(settings: PerceptionWorkerSettings) -> str:
    import torch

    if settings.device == "cuda" and not torch.cuda.is_available():
        raise ConfigError("device=cuda but torch sees no CUDA device")
    if settings.device == "cuda" or (settings.device == "auto" and torch.cuda.is_available()):
        return "cuda"
    return "cpu"


def caption_of(labels: Sequence[str]) -> tuple[str, list[tuple[int, int]]]:
    """``"a . b ."`` and each label's character span in it."""
    parts: list[str] = []
    spans: list[tuple[int, int]] = []
    pos = 0
    for label in labels:
        text = " ".join(label.lower().split())
        spans.append((pos, pos + len(text)))
        parts.append(text)
        pos += len(text) + 3  # " . "
    return " . ".join(parts) + " .", spans


def nms(xyxy: NDArray[np.float64], scores: NDArray[np.float64], iou: float) -> list[int]:
    """Greedy non-maximum suppression; indices kept, best first."""
    order = list(np.argsort(-scores, kind="stable"))
    keep: list[int] = []
    areas = (xyxy[:, 2] - xyxy[:, 0]).clip(0) * (xyxy[:, 3] - xyxy[:, 1]).clip(0)
    while order:
        i = order.pop(0)
        keep.append(i)
        rest = np.array(order, dtype=np.int64)
        if not len(rest):
            break
        x0 = np.maximum(xyxy[i, 0], xyxy[rest, 0])
        y0 = np.maximum(xyxy[i, 1], xyxy[rest, 1])
        x1 = np.minimum(xyxy[i, 2], xyxy[rest, 2])
        y1 = np.minimum(xyxy[i, 3], xyxy[rest, 3])
        inter = (x1 - x0).clip(0) * (y1 - y0).clip(0)
        union = areas[i] + areas[rest] - inter
        overlap = np.where(union > 0, inter / np.maximum(union, 1e-9), 0.0)
        order = [int(j) for j, o in zip(rest, overlap, strict=True) if o <= iou]
    return keep


@DETECTORS.register("gdino_sam")
class GroundingDinoSam(Detector):
    accepts_empty_labels = False
    uses_torch = True

    @classmethod
    def check_settings(cls, settings: PerceptionWorkerSettings) -> None:
        check_model_dir(settings.gdino_dir, "Grounding DINO", "GEONAV_WORKER_GDINO_DIR", tokenizer=True)
        check_model_dir(settings.sam_dir, "SAM", "GEONAV_WORKER_SAM_DIR")

    def __init__(self, settings: PerceptionWorkerSettings) -> None:
        super().__init__(settings)
        self.check_settings(settings)
        import torch

        self._torch = torch
        self._device = resolve_device(settings)
        self._dtype = torch.float16 if self._device == "cuda" else torch.float32
        assert settings.gdino_dir is not None and settings.sam_dir is not None
        self.gdino = load_grounding_dino(settings.gdino_dir, self._device, self._dtype)
        self.sam = load_sam(settings.sam_dir, self._device, self._dtype)
        self._max_text_len = int(getattr(self.gdino.model.config, "max_text_len", 256))
        self._prompts: dict[tuple[str, ...], TextPrompt] = {}

    @property
    def device(self) -> str:
        return self._device

    # --- text ----------------------------------------------------------------------------

    def prompt(self, labels: tuple[str, ...]) -> TextPrompt:
        """Tokenized caption for ``labels`` (cached: an episode's labels do not change)."""
        cached = self._prompts.get(labels)
        if cached is not None:
            return cached
        caption, spans = caption_of(labels)
        enc = self.gdino.tokenizer(
            caption, return_offsets_mapping=True, truncation=True, max_length=self._max_text_len, return_tensors="pt"
        )
        offsets = enc.pop("offset_mapping")[0].tolist()
        token_labels = np.zeros((len(labels), len(offsets)), dtype=bool)
        for t, (start, end) in enumerate(offsets):
            if end <= start:
                continue  # special tokens
            for i, (s, e) in enumerate(spans):
                if start >= s and end <= e:
                    token_labels[i, t] = True
        if not token_labels.any(axis=1).all():
            missing = [labels[i] for i in np.flatnonzero(~token_labels.any(axis=1))]
            log.warning("labels beyond the text length of %d tokens are ignored: %s", self._max_text_len, missing)
        encoding = {k: v.to(self._device) for k, v in enc.items()}
        prompt = TextPrompt(labels, encoding, token_labels)
        if len(self._prompts) > 256:
            self._prompts.clear()
        self._prompts[labels] = prompt
        return prompt

    # --- detection -----------------------------------------------------------------------

    def detect(
        self, frames: Sequence[RGBImage], headers: Sequence[ObservationHeader], labels: Sequence[str]
    ) -> list[list[Detection]]:
        if not labels:
            raise InvalidInput("gdino_sam needs at least one label")
        prompt = self.prompt(tuple(labels))
        out: list[list[Detection]] = [[] for _ in frames]
        by_size: dict[int, list[int]] = {}
        for i, f in enumerate(frames):
            by_size.setdefault(f.shape[0], []).append(i)
        for idxs in by_size.values():
            subset = [frames[i] for i in idxs]
            boxes = self._boxes(subset, prompt)
            boxes = [self._filter(b, FrameGeometry.of(headers[i]).gsd) for b, i in zip(boxes, idxs, strict=True)]
            masks = self._masks(subset, boxes)
            for j, i in enumerate(idxs):
                out[i] = self._detections(frames[i], headers[i], boxes[j], masks[j], prompt)
        return out

    def _boxes(self, frames: list[RGBImage], prompt: TextPrompt) -> list[Boxes]:
        torch = self._torch
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        pix = self.gdino.image_processor(images=images, return_tensors="pt")
        n = len(frames)
        text = {k: v.expand(n, -1) for k, v in prompt.encoding.items()}
        with torch.inference_mode():
            outputs = self.gdino.model(
                pixel_values=pix["pixel_values"].to(self._device, self._dtype),
                pixel_mask=pix["pixel_mask"].to(self._device),
                **text,
            )
        t = prompt.token_labels.shape[1]
        probs = torch.sigmoid(outputs.logits[:, :, :t].float()).cpu().numpy()  # B×Q×T
        pred = outputs.pred_boxes.float().cpu().numpy()  # B×Q×4 (cx, cy, w, h), normalised
        result = []
        for b, frame in enumerate(frames):
            size = frame.shape[0]
            per_label = np.stack(
                [
                    probs[b][:, row].max(axis=1) if row.any() else np.zeros(probs.shape[1])
                    for row in prompt.token_labels
                ],
                axis=1,
            )  # Q×L
            best = per_label.argmax(axis=1)
            score = per_label[np.arange(len(best)), best]
            keep = (score >= self.settings.box_threshold) & (score >= self.settings.text_threshold)
            cx, cy, w, h = (pred[b][:, k] * size for k in range(4))
            xyxy = np.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], axis=1).clip(0, size - 1)
            result.append(Boxes(xyxy[keep].astype(np.float64), score[keep].astype(np.float64), best[keep]))
        return result

    def _filter(self, boxes: Boxes, gsd: float) -> Boxes:
        """Drop huge boxes (the reference's 50 m side / 3000 m² rule), per-label NMS, keep the best."""
        s = self.settings
        w_m = (boxes.xyxy[:, 2] - boxes.xyxy[:, 0]) * gsd
        h_m = (boxes.xyxy[:, 3] - boxes.xyxy[:, 1]) * gsd
        ok = (np.maximum(w_m, h_m) < s.max_box_side_m) & (w_m * h_m < s.max_box_area_m2) & (w_m > 0) & (h_m > 0)
        xyxy, scores, lab = boxes.xyxy[ok], boxes.scores[ok], boxes.label_idx[ok]
        keep: list[int] = []
        for label in np.unique(lab):
            idx = np.flatnonzero(lab == label)
            keep.extend(int(idx[k]) for k in nms(xyxy[idx], scores[idx], NMS_IOU))
        keep.sort(key=lambda k: (-scores[k], k))
        keep = keep[: s.max_detections]
        return Boxes(xyxy[keep], scores[keep], lab[keep])

    def _masks(self, frames: list[RGBImage], boxes: list[Boxes]) -> list[list[NDArray[np.bool_]]]:
        torch = self._torch
        from PIL import Image

        if not any(len(b.scores) for b in boxes):
            return [[] for _ in frames]
        proc = self.sam.image_processor
        pix = proc(images=[Image.fromarray(f) for f in frames], return_tensors="pt")
        out: list[list[NDArray[np.bool_]]] = []
        with torch.inference_mode():
            embeddings = self.sam.model.get_image_embeddings(pix["pixel_values"].to(self._device, self._dtype))
            for j, b in enumerate(boxes):
                masks: list[NDArray[np.bool_]] = []
                original = pix["original_sizes"][j : j + 1]
                reshaped = pix["reshaped_input_sizes"][j : j + 1]
                scale = float(reshaped[0].max()) / float(original[0].max())
                for start in range(0, len(b.scores), SAM_BOX_CHUNK):
                    chunk = torch.tensor(b.xyxy[start : start + SAM_BOX_CHUNK] * scale, dtype=self._dtype)
                    res = self.sam.model(
                        image_embeddings=embeddings[j : j + 1],
                        input_boxes=chunk[None].to(self._device),
                        multimask_output=True,
                    )
                    best = res.iou_scores[0].float().argmax(dim=-1)  # per box
                    chosen = res.pred_masks[0][torch.arange(len(best)), best][:, None].float()  # K×1×h×w
                    full = proc.post_process_masks(chosen[None].cpu(), original, reshaped)[0]  # K×1×H×W
                    masks.extend(m[0].numpy().astype(bool) for m in full)
                out.append(masks)
        return out

    def _detections(
        self,
        frame: RGBImage,
        header: ObservationHeader,
        boxes: Boxes,
        masks: list[NDArray[np.bool_]],
        prompt: TextPrompt,
    ) -> list[Detection]:
        geom = FrameGeometry.of(header)
        gains = grey_world_gains(frame)
        out: list[Detection] = []
        for k in range(len(boxes.scores)):
            x0, y0, x1, y1 = (round(v) for v in boxes.xyxy[k])
            x1, y1 = max(x1, x0 + 1), max(y1, y0 + 1)
            mask = masks[k] if k < len(masks) else None
            if mask is not None:  # a mask never leaves its prompt box (plus a small margin)
                mx, my = max(2, (x1 - x0) // 20), max(2, (y1 - y0) // 20)
                clipped = np.zeros_like(mask)
                clipped[max(0, y0 - my) : y1 + my + 1, max(0, x0 - mx) : x1 + mx + 1] = True
                mask = mask & clipped
            if mask is not None and mask.any():
                rows, cols = np.nonzero(mask)
                r0, r1, c0, c1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
                crop = mask[r0:r1, c0:c1].astype(np.uint8)
            else:  # SAM found nothing inside the box: the box itself is the mask
                r0, r1, c0, c1 = y0, y1, x0, x1
                crop = np.ones((r1 - r0, c1 - c0), dtype=np.uint8)
            phrase = prompt.labels[int(boxes.label_idx[k])]
            blob = blob_from_mask(
                crop,
                frame[r0:r1, c0:c1],
                phrase_class(phrase),
                float(boxes.scores[k]),
                gsd=geom.gsd,
                offset=(int(c0), int(r0)),
                simplify_px=1.0,
                phrase=phrase,
                gains=gains,
            )
            det = to_detection(blob, geom) if blob is not None else None
            if det is not None:
                out.append(det)
        return out
