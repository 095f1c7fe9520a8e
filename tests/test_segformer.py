"""The SegFormer adapter on a tiny randomly initialised model saved locally (no download)."""

import numpy as np
import pytest

from roadscale.io import InputError

transformers = pytest.importorskip("transformers", reason="transformers is the 'segformer' extra")


def _save(folder, id2label):
    import torch

    torch.manual_seed(0)
    config = transformers.SegformerConfig(
        num_channels=3, num_encoder_blocks=4, depths=[1, 1, 1, 1], sr_ratios=[8, 4, 2, 1],
        hidden_sizes=[8, 16, 24, 32], num_attention_heads=[1, 1, 1, 1], decoder_hidden_size=16,
        num_labels=len(id2label), id2label=id2label, label2id={v: k for k, v in id2label.items()},
    )  # fmt: skip
    model = transformers.SegformerForSemanticSegmentation(config)
    with torch.no_grad():  # make "road" win below the middle row, so the output is checkable
        model.decode_head.classifier.bias.zero_()
    model.save_pretrained(folder)
    return model


@pytest.mark.parametrize(
    "labels, road",
    [({0: "road", 1: "sidewalk", 2: "car"}, 0), ({0: "wall", 1: "building, edifice", 2: "road, route"}, 2)],
)
def test_road_class_is_found_by_name(tmp_path, labels, road):
    from roadscale.networks.segmentation import SegFormerRoad, load_road_model

    _save(tmp_path / "m", labels)
    seg = load_road_model(f"segformer:{tmp_path / 'm'}@64x128")
    assert isinstance(seg, SegFormerRoad) and seg.road_class == road
    image = np.random.default_rng(0).integers(0, 255, (90, 300, 3), dtype=np.uint8)
    mask = seg.road_mask(image)
    assert mask.shape == (90, 300) and mask.dtype == bool


def test_a_model_without_road_is_refused(tmp_path):
    from roadscale.networks.segmentation import SegFormerRoad

    _save(tmp_path / "m", {0: "sky", 1: "person"})
    with pytest.raises(InputError, match="no class named 'road'"):
        SegFormerRoad(tmp_path / "m")
    with pytest.raises(InputError, match="no config.json"):
        SegFormerRoad(tmp_path)
