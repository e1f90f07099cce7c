"""Fixtures for the detector tests: real photos (BGR) and tiny ONNX graphs built with onnx.helper."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np
import pytest


@pytest.fixture(scope="session")
def coffee_bgr() -> np.ndarray:
    import skimage.data as skimage_data
    return np.ascontiguousarray(skimage_data.coffee()[:, :, ::-1])


@pytest.fixture(scope="session")
def astronaut_bgr() -> np.ndarray:
    import skimage.data as skimage_data
    return np.ascontiguousarray(skimage_data.astronaut()[:, :, ::-1])


@pytest.fixture(scope="session")
def nanodet():
    from hybridfocus.detect import NanoDetDetector

    return NanoDetDetector()


def build_const_model(
    path: Path,
    output: np.ndarray,
    *,
    input_shape: list = (1, 3, 64, 64),
    metadata: dict[str, str] | None = None,
    input_type: str = "float32",
) -> Path:
    """An ONNX graph whose single output is ``output`` (+ 0 * sum(input)), so it uses its input."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    elem = {"float32": TensorProto.FLOAT, "float16": TensorProto.FLOAT16, "uint8": TensorProto.UINT8}[input_type]
    inp = helper.make_tensor_value_info("images", elem, list(input_shape))
    out = helper.make_tensor_value_info("output0", TensorProto.FLOAT, list(output.shape))
    nodes = []
    src = "images"
    if input_type != "float32":
        nodes.append(helper.make_node("Cast", ["images"], ["images_f"], to=TensorProto.FLOAT))
        src = "images_f"
    nodes += [
        helper.make_node("ReduceSum", [src], ["s"], keepdims=0),
        helper.make_node("Mul", ["s", "zero"], ["z"]),
        helper.make_node("Add", ["const", "z"], ["output0"]),
    ]
    inits = [
        numpy_helper.from_array(np.asarray(output, np.float32), "const"),
        numpy_helper.from_array(np.array(0.0, np.float32), "zero"),
    ]
    graph = helper.make_graph(nodes, "tiny_yolo", [inp], [out], initializer=inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)], producer_name="hybridfocus-test")
    model.ir_version = 8
    for k, v in (metadata or {}).items():
        entry = model.metadata_props.add()
        entry.key, entry.value = k, v
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


@pytest.fixture
def make_const_model(tmp_path) -> Callable[..., Path]:
    counter = iter(range(1000))

    def make(output: np.ndarray, **kwargs) -> Path:
        return build_const_model(tmp_path / f"model{next(counter)}.onnx", output, **kwargs)

    return make
