#!/usr/bin/env python
"""Benchmark of the detector backends: ms per 640 x 480 image on one core (prints one JSON line).

- ``nanodet``: the shipped NanoDet-m COCO model (``NanoDetDetector``), end to end
  (resize + normalise, onnxruntime inference, decoding, NMS) on scikit-image's ``coffee``
  photo resized to 640 x 480; target <= 60 ms.
- ``yolov8_format``: the generic YOLOv8/YOLO11 decoder (``YoloOnnxDetector``, letterbox to
  640 x 640) on a **synthetic YOLOv8n-shaped ONNX graph** built here with ``onnx.helper``:
  YOLOv8n's layer widths and structure (Conv-SiLU stem, C2f blocks, SPPF, FPN/PAN neck,
  decoupled head, DFL decoding, output [1, 84, 8400]) with *random* weights, because no
  YOLOv8 weight file is available offline. Its compute matches YOLOv8n's (the JSON reports
  the graph's GFLOPs next to YOLOv8n's published 8.7), so the timing stands for a real
  ``yolo export model=yolov8n.pt format=onnx`` file; its detections mean nothing.

One core: the process is pinned to one CPU (``os.sched_setaffinity``) where the OS allows,
onnxruntime runs with ``intra_op_num_threads=1`` and OpenCV with ``cv2.setNumThreads(1)``.
Usage: ``python bench/detector.py [--repeats 30]``. Needs ``onnx`` (the ``test`` extra).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

YOLOV8N_PUBLISHED_GFLOPS = 8.7
YOLOV8N_PUBLISHED_PARAMS_M = 3.2


class _GraphBuilder:
    """A tiny helper over onnx.helper that also counts multiply-accumulates and parameters."""

    def __init__(self, seed: int = 0) -> None:
        from onnx import helper, numpy_helper

        self.helper, self.numpy_helper = helper, numpy_helper
        self.rng = np.random.default_rng(seed)
        self.nodes: list = []
        self.inits: list = []
        self.count = 0
        self.macs = 0
        self.params = 0

    def _name(self, prefix: str) -> str:
        self.count += 1
        return f"{prefix}_{self.count}"

    def const(self, arr: np.ndarray, prefix: str = "const") -> str:
        name = self._name(prefix)
        self.inits.append(self.numpy_helper.from_array(np.asarray(arr), name))
        return name

    def op(self, op_type: str, inputs: list[str], **attrs) -> str:
        out = self._name(op_type.lower())
        self.nodes.append(self.helper.make_node(op_type, inputs, [out], **attrs))
        return out

    def conv(self, x: str, hw: int, cin: int, cout: int, k: int = 1, s: int = 1, act: bool = True, bias: float = 0.0):
        """Conv (+ folded BN) + SiLU, as in ultralytics exports; returns (output, output size)."""
        w = self.rng.normal(0.0, math.sqrt(1.0 / (cin * k * k)), (cout, cin, k, k)).astype(np.float32)
        b = np.full(cout, bias, np.float32)
        y = self.op("Conv", [x, self.const(w, "w"), self.const(b, "b")], kernel_shape=[k, k], strides=[s, s], pads=[k // 2] * 4)
        out_hw = (hw + 2 * (k // 2) - k) // s + 1
        self.macs += out_hw * out_hw * cout * cin * k * k
        self.params += w.size + b.size
        if act:
            y = self.op("Mul", [y, self.op("Sigmoid", [y])])
        return y, out_hw

    def c2f(self, x: str, hw: int, cin: int, cout: int, n: int, shortcut: bool) -> str:
        c = cout // 2
        y, _ = self.conv(x, hw, cin, 2 * c)
        a, b = self._name("split_a"), self._name("split_b")
        self.nodes.append(self.helper.make_node("Split", [y, self.const(np.array([c, c], np.int64), "sp")], [a, b], axis=1))
        parts = [a, b]
        for _ in range(n):
            t, _ = self.conv(parts[-1], hw, c, c, 3)
            t, _ = self.conv(t, hw, c, c, 3)
            parts.append(self.op("Add", [parts[-1], t]) if shortcut else t)
        cat = self.op("Concat", parts, axis=1)
        return self.conv(cat, hw, (2 + n) * c, cout)[0]

    def sppf(self, x: str, hw: int, cin: int, cout: int) -> str:
        c = cin // 2
        y, _ = self.conv(x, hw, cin, c)
        pools = [y]
        for _ in range(3):
            pools.append(self.op("MaxPool", [pools[-1]], kernel_shape=[5, 5], strides=[1, 1], pads=[2, 2, 2, 2]))
        return self.conv(self.op("Concat", pools, axis=1), hw, 4 * c, cout)[0]

    def upsample(self, x: str) -> str:
        return self.op("Resize", [x, "", self.const(np.array([1, 1, 2, 2], np.float32), "scales")], mode="nearest")


def build_yolov8n_shaped_onnx(path: Path, imgsz: int = 640, nc: int = 80, seed: int = 0) -> dict:
    """Write a YOLOv8n-shaped, randomly initialised detection graph; return its stats."""
    import onnx
    from onnx import TensorProto, helper

    from hybridfocus.detect import COCO_CLASSES

    g = _GraphBuilder(seed)
    x, hw = g.conv("images", imgsz, 3, 16, 3, 2)          # 0  P1/2
    x, hw = g.conv(x, hw, 16, 32, 3, 2)                    # 1  P2/4
    x = g.c2f(x, hw, 32, 32, 1, True)                      # 2
    x, hw = g.conv(x, hw, 32, 64, 3, 2)                    # 3  P3/8
    p3 = g.c2f(x, hw, 64, 64, 2, True)                     # 4
    x, hw = g.conv(p3, hw, 64, 128, 3, 2)                  # 5  P4/16
    p4 = g.c2f(x, hw, 128, 128, 2, True)                   # 6
    x, hw = g.conv(p4, hw, 128, 256, 3, 2)                 # 7  P5/32
    x = g.c2f(x, hw, 256, 256, 1, True)                    # 8
    p5 = g.sppf(x, hw, 256, 256)                           # 9
    s8, s16, s32 = imgsz // 8, imgsz // 16, imgsz // 32
    h12 = g.c2f(g.op("Concat", [g.upsample(p5), p4], axis=1), s16, 384, 128, 1, False)   # 10-12
    o3 = g.c2f(g.op("Concat", [g.upsample(h12), p3], axis=1), s8, 192, 64, 1, False)     # 13-15
    d, _ = g.conv(o3, s8, 64, 64, 3, 2)
    o4 = g.c2f(g.op("Concat", [d, h12], axis=1), s16, 192, 128, 1, False)                # 16-18
    d, _ = g.conv(o4, s16, 128, 128, 3, 2)
    o5 = g.c2f(g.op("Concat", [d, p5], axis=1), s32, 384, 256, 1, False)                 # 19-21

    reg_max, c2, c3 = 16, 64, max(64, min(nc, 100))
    levels = []
    for feat, ch, size in ((o3, 64, s8), (o4, 128, s16), (o5, 256, s32)):
        b, _ = g.conv(feat, size, ch, c2, 3)
        b, _ = g.conv(b, size, c2, c2, 3)
        b, _ = g.conv(b, size, c2, 4 * reg_max, 1, act=False)
        c, _ = g.conv(feat, size, ch, c3, 3)
        c, _ = g.conv(c, size, c3, c3, 3)
        c, _ = g.conv(c, size, c3, nc, 1, act=False, bias=-7.0)  # low scores, like a real model on a clean scene
        cat = g.op("Concat", [b, c], axis=1)
        levels.append(g.op("Reshape", [cat, g.const(np.array([1, 4 * reg_max + nc, size * size], np.int64), "shape")]))
    allp = g.op("Concat", levels, axis=2)
    n_anchor = s8 * s8 + s16 * s16 + s32 * s32
    box_name, cls_name = "box_raw", "cls_raw"
    g.nodes.append(helper.make_node("Split", [allp, g.const(np.array([4 * reg_max, nc], np.int64), "sp")], [box_name, cls_name], axis=1))
    # DFL: softmax over 16 bins per side, expectation over 0..15
    dfl = g.op("Reshape", [box_name, g.const(np.array([1, 4, reg_max, n_anchor], np.int64), "shape")])
    dfl = g.op("Softmax", [dfl], axis=2)
    dfl = g.op("Mul", [dfl, g.const(np.arange(reg_max, dtype=np.float32).reshape(1, 1, reg_max, 1), "bins")])
    dist = g.op("ReduceSum", [dfl, g.const(np.array([2], np.int64), "axes")], keepdims=0)  # [1, 4, A]
    anchors, strides = [], []
    for stride, size in ((8, s8), (16, s16), (32, s32)):
        yy, xx = np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5, indexing="ij")
        anchors.append(np.stack([xx.ravel(), yy.ravel()]))
        strides.append(np.full(size * size, stride))
    anc = g.const(np.concatenate(anchors, 1)[None].astype(np.float32), "anchors")
    strd = g.const(np.concatenate(strides)[None, None].astype(np.float32), "strides")
    lt, rb = g._name("lt"), g._name("rb")
    g.nodes.append(helper.make_node("Split", [dist, g.const(np.array([2, 2], np.int64), "sp")], [lt, rb], axis=1))
    x1y1 = g.op("Sub", [anc, lt])
    x2y2 = g.op("Add", [anc, rb])
    cxy = g.op("Mul", [g.op("Add", [x1y1, x2y2]), g.const(np.array(0.5, np.float32), "half")])
    wh = g.op("Sub", [x2y2, x1y1])
    xywh = g.op("Mul", [g.op("Concat", [cxy, wh], axis=1), strd])
    out = g.op("Concat", [xywh, g.op("Sigmoid", [cls_name])], axis=1)
    g.nodes.append(helper.make_node("Identity", [out], ["output0"]))

    graph = helper.make_graph(
        g.nodes,
        "yolov8n_shaped_random",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, imgsz, imgsz])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, 4 + nc, n_anchor])],
        initializer=g.inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)], producer_name="hybridfocus-bench")
    model.ir_version = 8
    meta = {
        "names": str(dict(enumerate(COCO_CLASSES))),
        "imgsz": str([imgsz, imgsz]),
        "stride": "32",
        "task": "detect",
        "description": "synthetic YOLOv8n-shaped graph with random weights (hybridfocus bench)",
    }
    for k, v in meta.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = k, v
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return {"gflops": round(2 * g.macs / 1e9, 2), "params_m": round(g.params / 1e6, 2), "output_shape": [1, 4 + nc, n_anchor]}


def _time(fn, repeats: int, warmup: int = 3) -> dict:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1000.0)
    t = np.array(times)
    return {"median": round(float(np.median(t)), 2), "p10": round(float(np.percentile(t, 10)), 2), "p90": round(float(np.percentile(t, 90)), 2)}


def _pin_one_core() -> list[int] | None:
    if not hasattr(os, "sched_setaffinity"):
        return None
    try:
        cpu = sorted(os.sched_getaffinity(0))[-1]
        os.sched_setaffinity(0, {cpu})
        return sorted(os.sched_getaffinity(0))
    except OSError:
        return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args(argv)

    cpus = _pin_one_core()
    import cv2
    import onnxruntime
    import skimage.data

    from hybridfocus.detect import NanoDetDetector, YoloOnnxDetector

    cv2.setNumThreads(1)
    image = cv2.resize(np.ascontiguousarray(skimage.data.coffee()[:, :, ::-1]), (640, 480), interpolation=cv2.INTER_AREA)
    result: dict = {
        "bench": "detector",
        "image": "skimage.data.coffee() resized to 640x480, BGR",
        "cpu_affinity": cpus,
        "cpu_count": os.cpu_count(),
        "intra_op_num_threads": 1,
        "repeats": args.repeats,
        "onnxruntime": onnxruntime.__version__,
        "python": platform.python_version(),
    }

    nano = NanoDetDetector(intra_op_num_threads=1)
    x = nano.preprocess(image)
    feed = {nano._input_name: x}
    dets = nano.detect(image)
    total = _time(lambda: nano.detect(image), args.repeats)
    result["nanodet"] = {
        "model": "nanodet-m-416-coco.onnx (shipped), input 416x416",
        "ms_per_image": total,
        "inference_ms": _time(lambda: nano._session.run(None, feed), args.repeats),
        "preprocess_ms": _time(lambda: nano.preprocess(image), args.repeats),
        "target_ms": 60,
        "meets_target": total["median"] <= 60,
        "detections": dets.labels,
    }

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "yolov8n_shaped_random.onnx"
        stats = build_yolov8n_shaped_onnx(path)
        yolo = YoloOnnxDetector(path, intra_op_num_threads=1)
        xy, _, _ = yolo.preprocess(image)
        yfeed = {yolo._input_name: xy}
        out = yolo._session.run(None, yfeed)[0]
        ydets = yolo.detect(image)
        result["yolov8_format"] = {
            "model": (
                "SYNTHETIC: YOLOv8n-shaped ONNX graph built with onnx.helper (C2f/SPPF/PAN neck/decoupled "
                "head/DFL, YOLOv8n widths), random weights, output [1, 84, 8400], letterboxed 640x640 input; "
                "timing stand-in for a real YOLOv8n export, detections meaningless"
            ),
            "graph_gflops": stats["gflops"],
            "graph_params_m": stats["params_m"],
            "yolov8n_published_gflops": YOLOV8N_PUBLISHED_GFLOPS,
            "yolov8n_published_params_m": YOLOV8N_PUBLISHED_PARAMS_M,
            "output_shape": list(out.shape),
            "output_finite": bool(np.isfinite(out).all()),
            "ms_per_image": _time(lambda: yolo.detect(image), args.repeats),
            "inference_ms": _time(lambda: yolo._session.run(None, yfeed), args.repeats),
            "detections": len(ydets),
        }
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
