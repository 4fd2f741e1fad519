"""The decoder's attention (app/translator/models/attention.py): the dot-product form
over the edges, as written, and a model built with it, saved and loaded."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from translator_fixture import save_tiny

from app.translator.config import ConfigError, ModelConfig
from app.translator.models.attention import DotAttention, WordAttention
from app.translator.store.folder import load_model


def test_dot_attention_is_the_scaled_product_of_the_query_and_each_key() -> None:
    torch.manual_seed(0)
    att = DotAttention(4, 3)
    h, keys, values = torch.randn(2, 4), torch.randn(2, 5, 4), torch.randn(2, 5, 6)
    mask = torch.tensor([[True] * 5, [True, True, False, True, False]])
    ctx, a = att(h, keys, values, mask)
    q = att.query(h)  # (2, 4)
    for r in range(2):
        scores = torch.tensor([float(q[r] @ keys[r, j]) / 2.0 if mask[r, j] else -float("inf")
                               for j in range(5)])  # 2.0: the square root of 4
        want = torch.softmax(scores, dim=0)
        torch.testing.assert_close(a[r], want)
        torch.testing.assert_close(ctx[r], want @ values[r])
    assert float(a[1, 2]) == 0.0 and float(a[1, 4]) == 0.0


def test_an_edge_pointer_takes_the_attention_its_config_names(tmp_path: Path) -> None:
    folder = save_tiny(tmp_path, "edge-pointer", cf_runs=False, edge_attention="dot")
    model, _, stored = load_model(folder)
    assert stored.model_config.edge_attention == "dot"
    assert isinstance(model.graph_att, DotAttention)
    assert isinstance(model.words_att, WordAttention)  # over the words it stays additive
    plain, _, _ = load_model(save_tiny(tmp_path, "edge-pointer", cf_runs=False))
    assert isinstance(plain.graph_att, WordAttention)  # the default, as every model so far


def test_a_config_without_the_field_reads_as_additive_and_a_wrong_one_is_named() -> None:
    data = ModelConfig(decoder="edge").to_dict()
    del data["edge_attention"]  # a model folder saved before the field
    assert ModelConfig.from_dict(data).edge_attention == "additive"
    with pytest.raises(ConfigError, match="edge_attention must be 'additive' or 'dot'"):
        ModelConfig(decoder="edge", edge_attention="cosine")  # type: ignore[arg-type]
