"""COCO-80 class names in the order detectors trained on COCO emit them.

The names are the official COCO category names (as used by NanoDet, YOLOv8/YOLO11 and
the COCO API), indexed 0..79 by the detector's contiguous class id. Darknet's older
``coco.names`` spellings (``tvmonitor``, ``diningtable``, ``aeroplane``...) are accepted as
aliases wherever class names are matched (see :func:`canonical_coco_name`).
"""

from __future__ import annotations

__all__ = ["COCO_CLASSES", "COCO_ALIASES", "canonical_coco_name"]

COCO_CLASSES: tuple[str, ...] = (
    "person", "bicycle", "car", "motorcycle", "airplane", "bus", "train", "truck", "boat",
    "traffic light", "fire hydrant", "stop sign", "parking meter", "bench", "bird", "cat",
    "dog", "horse", "sheep", "cow", "elephant", "bear", "zebra", "giraffe", "backpack",
    "umbrella", "handbag", "tie", "suitcase", "frisbee", "skis", "snowboard", "sports ball",
    "kite", "baseball bat", "baseball glove", "skateboard", "surfboard", "tennis racket",
    "bottle", "wine glass", "cup", "fork", "knife", "spoon", "bowl", "banana", "apple",
    "sandwich", "orange", "broccoli", "carrot", "hot dog", "pizza", "donut", "cake", "chair",
    "couch", "potted plant", "bed", "dining table", "toilet", "tv", "laptop", "mouse",
    "remote", "keyboard", "cell phone", "microwave", "oven", "toaster", "sink",
    "refrigerator", "book", "clock", "vase", "scissors", "teddy bear", "hair drier",
    "toothbrush",
)  # fmt: skip

#: Darknet / Pascal-VOC style spellings mapped to the COCO names above.
COCO_ALIASES: dict[str, str] = {
    "motorbike": "motorcycle",
    "aeroplane": "airplane",
    "sofa": "couch",
    "pottedplant": "potted plant",
    "diningtable": "dining table",
    "tvmonitor": "tv",
    "tv monitor": "tv",
    "cellphone": "cell phone",
    "mobile phone": "cell phone",
    "hair dryer": "hair drier",
    "doughnut": "donut",
}


def canonical_coco_name(name: str) -> str:
    """Return the COCO spelling of ``name`` (lower case, ``_`` as space, aliases resolved).

    Names that are not COCO classes are returned normalised but otherwise unchanged.
    """
    key = " ".join(str(name).strip().lower().replace("_", " ").split())
    return COCO_ALIASES.get(key, key)
