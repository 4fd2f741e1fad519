"""Training: seeded, checkpointed every epoch, resumable, with early stopping on dev EM.

A run lives in a folder:

- ``run.json``: model and training configs and a digest of the data; a rerun with
  other settings in the same folder is refused.
- ``featurizer.json``: vocabularies and preprocessing, fixed at the first start.
- ``checkpoint.pt``: the state after the last finished epoch (model, optimiser,
  early-stopping counters, history, wall time). After an interruption (even
  ``kill -9``) the same command continues from there.
- ``best.pt``: the weights with the best dev EM so far.
- ``epochs/N.pt``: the weights after epoch ``N``, every epoch, for averaging a run's
  last epochs (:func:`app.translator.training.averaging.tail_mean`).
- ``done.json``: written last; a finished run is loaded, not retrained.

Randomness: the parameters are initialised after ``torch.manual_seed(seed)``;
epoch ``k`` draws its batch order from ``random.Random``, its dropout from a
``torch.manual_seed`` and its scheduled-sampling choices from a
``torch.Generator``, all seeded with ``(seed, k)``. A resumed run therefore
replays exactly what an uninterrupted one would have done.
"""

from __future__ import annotations

import hashlib
import json
import os
import random
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from tqdm import tqdm

from app.data.chaining import chain_examples
from app.data.dataset import Example
from app.maps.schema import NavMap
from app.translator.batch import Item, collate
from app.translator.config import ConfigError, ModelConfig, TrainConfig
from app.translator.errors import TranslatorError
from app.translator.evaluate import evaluate_items
from app.translator.featurizer import Featurizer
from app.translator.models.interface import build_model

__all__ = ["RunMismatch", "RunResult", "epoch_batches", "epoch_weights", "load_embeddings",
           "load_run", "train_run"]

Data = tuple[Sequence[Example], dict[str, NavMap]]


class RunMismatch(TranslatorError):
    """A run folder holds a run with other settings or other data."""


@dataclass
class RunResult:
    run_dir: Path
    model: torch.nn.Module  # the best weights, in eval mode
    featurizer: Featurizer
    model_config: ModelConfig
    train_config: TrainConfig
    history: list[dict[str, Any]]  # one entry per epoch
    best_epoch: int
    best_dev_em: float
    wall_seconds: float  # training time summed over every sitting
    cached: bool  # True when the run was already finished and only loaded
    info: dict[str, Any] = field(default_factory=dict)


def data_digest(examples: Sequence[Example]) -> str:
    h = hashlib.sha256()
    for ex in examples:
        h.update(f"{ex.map_id}\t{ex.start}\t{ex.instruction}\t{ex.plan}\n".encode())
    return h.hexdigest()[:16]


def _save(obj: Any, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def epoch_weights(run_dir: Path, epoch: int) -> Path:
    """Where a run keeps its weights after ``epoch`` (1-based)."""
    folder = run_dir / "epochs"
    folder.mkdir(exist_ok=True)
    return folder / f"{epoch}.pt"


def _write_json(path: Path, doc: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def epoch_batches(lengths: Sequence[tuple[int, int]], batch_size: int, rng: random.Random, *,
                  bucket: int = 8) -> list[list[int]]:
    """Shuffled batches of indices, each of rows with similar lengths.

    ``lengths`` are (triplets, words) per item. The shuffled items are cut into
    chunks of ``bucket`` batches; a chunk is sorted by map size and cut into
    pairs of batches, and each pair is sorted by instruction length. Less padding
    for the graph encoder, both attentions and the instruction encoder; every
    item still appears once per epoch.

    >>> [len(b) for b in epoch_batches([(5, 5)] * 10, 4, random.Random(0), bucket=1)]
    [2, 4, 4]
    """
    order = list(range(len(lengths)))
    rng.shuffle(order)
    batches: list[list[int]] = []
    chunk = batch_size * max(1, bucket)
    for lo in range(0, len(order), chunk):
        part = order[lo: lo + chunk]
        if bucket > 1:
            part = sorted(part, key=lambda i: lengths[i][0])
            pair = 2 * batch_size
            part = [i for k in range(0, len(part), pair)
                    for i in sorted(part[k: k + pair], key=lambda i: lengths[i][1])]
        batches.extend(part[i: i + batch_size] for i in range(0, len(part), batch_size))
    rng.shuffle(batches)
    return batches


def load_embeddings(spec: str | None, featurizer: Featurizer, dim: int, seed: int
                    ) -> tuple[torch.Tensor | None, dict[str, Any]]:
    """``None``, a GloVe-format file path, or ``"wordpiece"`` (the packaged MiniLM table)."""
    if spec is None:
        return None, {"embeddings": "learned"}
    from app.text.embeddings import load_glove, load_wordpiece_vectors
    if spec == "wordpiece":
        vectors, coverage = load_wordpiece_vectors(featurizer.words, dim, seed=seed)
    else:
        vectors, coverage = load_glove(spec, featurizer.words, dim=dim, seed=seed)
    return vectors, {"embeddings": str(spec), "embedding_coverage": round(coverage, 4)}


def _run_doc(mc: ModelConfig, tc: TrainConfig, train: Data, dev: Data,
             embeddings: str | None) -> dict[str, Any]:
    return {"model": mc.to_dict(), "train": tc.to_dict(), "embeddings": embeddings,
            "data": {"train": data_digest(train[0]), "dev": data_digest(dev[0]),
                     "train_n": len(train[0]), "dev_n": len(dev[0])}}


def _normalized(doc: dict[str, Any]) -> dict[str, Any]:
    """A saved run document with the configs' fields added since filled with defaults
    (a new field's default keeps what runs did before it existed)."""
    out = dict(doc)
    try:
        out["model"] = ModelConfig.from_dict(doc["model"]).to_dict()
        out["train"] = TrainConfig.from_dict(doc["train"]).to_dict()
    except (KeyError, ConfigError):
        return doc
    return json.loads(json.dumps(out, sort_keys=True))


def _open_run(run_dir: Path, doc: dict[str, Any]) -> None:
    """Start the run's folder, or check that it holds this run.

    An unfinished run may take another epoch cap: epochs do not depend on the cap, so
    the run ends as one started with that cap would, as long as it has not trained more
    epochs than the cap already.
    """
    run_dir.mkdir(parents=True, exist_ok=True)
    path = run_dir / "run.json"
    if not path.exists():
        _write_json(path, doc)
        return
    old = _normalized(json.loads(path.read_text(encoding="utf-8")))
    new = json.loads(json.dumps(doc, sort_keys=True))
    if old == new:
        return
    if _only_cap_differs(old, new) and not (run_dir / "done.json").exists():
        done = _epochs_done(run_dir)
        if done > new["train"]["max_epochs"]:
            raise RunMismatch(f"run folder {run_dir} has trained {done} epochs, more than "
                              f"the new cap of {new['train']['max_epochs']}")
        _write_json(path, doc)
        return
    changed = sorted(k for k in doc if old.get(k) != new[k])
    raise RunMismatch(f"run folder {run_dir} holds a run with other settings "
                      f"({', '.join(changed)}); delete it or choose another folder")


def _only_cap_differs(old: dict[str, Any], new: dict[str, Any]) -> bool:
    def capless(d: dict[str, Any]) -> dict[str, Any]:
        return {**d, "train": {k: v for k, v in d.get("train", {}).items() if k != "max_epochs"}}
    return capless(old) == capless(new)


def _epochs_done(run_dir: Path) -> int:
    ckpt = run_dir / "checkpoint.pt"
    if not ckpt.exists():
        return 0
    return int(torch.load(ckpt, weights_only=False)["state"]["epoch"])


def train_run(run_dir: str | Path, model_config: ModelConfig, train_config: TrainConfig,
              train: Data, dev: Data, *, embeddings: str | None = None, progress: bool = True,
              max_epochs_this_sitting: int | None = None,
              on_epoch: Callable[[dict[str, Any]], None] | None = None) -> RunResult:
    """Train (or resume, or load) one run; returns the best model by dev EM.

    ``max_epochs_this_sitting`` stops after that many epochs without finishing
    the run (as an interruption would); the next call resumes.
    """
    run_dir = Path(run_dir)
    mc, tc = model_config, train_config
    torch.set_num_threads(tc.num_threads)
    _open_run(run_dir, _run_doc(mc, tc, train, dev, embeddings))
    t_setup = time.perf_counter()
    featurizer, model, emb_info = _start(run_dir, mc, tc, train, embeddings)
    done_path = run_dir / "done.json"
    if done_path.exists():
        return _load_finished(run_dir, model, featurizer, mc, tc, cached=True)
    chained = chain_examples(train[0], tc.chained, seed=tc.seed, max_words=mc.max_words)
    train_items = featurizer.items([*train[0], *chained], train[1])
    dev_items = featurizer.items(dev[0], dev[1])
    optim = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=tc.lr,
                             weight_decay=tc.weight_decay)
    state: dict[str, Any] = {"epoch": 0, "best_em": -1.0, "best_epoch": 0, "bad": 0,
                             "history": [], "wall": 0.0}
    ckpt_path = run_dir / "checkpoint.pt"
    if ckpt_path.exists():
        ckpt = torch.load(ckpt_path, weights_only=False)
        model.load_state_dict(ckpt["model"])
        optim.load_state_dict(ckpt["optim"])
        state = ckpt["state"]
    state["wall"] += time.perf_counter() - t_setup
    info = {**emb_info, "truncation": {"train": Featurizer.truncation_report(train_items),
                                       "dev": Featurizer.truncation_report(dev_items)}}
    sitting = 0
    while state["epoch"] < tc.max_epochs:
        if state["epoch"] >= tc.min_epochs and state["bad"] >= tc.patience:
            break
        if max_epochs_this_sitting is not None and sitting >= max_epochs_this_sitting:
            return RunResult(run_dir, model.eval(), featurizer, mc, tc, state["history"],
                             state["best_epoch"], state["best_em"], state["wall"], False, info)
        record = _epoch(model, optim, train_items, dev_items, tc, mc, state["epoch"], progress)
        state["epoch"] += 1
        state["wall"] += record["seconds"]
        if record["dev_em"] > state["best_em"]:
            state.update(best_em=record["dev_em"], best_epoch=state["epoch"], bad=0)
            _save(model.state_dict(), run_dir / "best.pt")
        else:
            state["bad"] += 1
        state["history"].append(record)
        _save(model.state_dict(), epoch_weights(run_dir, state["epoch"]))
        _save({"model": model.state_dict(), "optim": optim.state_dict(), "state": state},
              ckpt_path)
        sitting += 1
        if on_epoch is not None:
            on_epoch(record)
    _write_json(done_path, {"best_epoch": state["best_epoch"], "best_dev_em": state["best_em"],
                            "epochs": state["epoch"], "wall_seconds": round(state["wall"], 3),
                            "history": state["history"], "info": info})
    return _load_finished(run_dir, model, featurizer, mc, tc, cached=False)


def _start(run_dir: Path, mc: ModelConfig, tc: TrainConfig, train: Data,
           embeddings: str | None) -> tuple[Featurizer, torch.nn.Module, dict[str, Any]]:
    """The run's featurizer (built at the first start, then read back), its freshly seeded
    model with the word vectors and route memory it starts from, and the vectors' record."""
    fz_path = run_dir / "featurizer.json"
    if fz_path.exists():
        featurizer = Featurizer.from_dict(json.loads(fz_path.read_text(encoding="utf-8")))
    else:
        featurizer = Featurizer.build(train[0], train[1], ordered=mc.ordered_triplets,
                                      max_triplets=mc.max_triplets, max_words=mc.max_words,
                                      min_word_count=tc.min_word_count)
        _write_json(fz_path, featurizer.to_dict())
    vectors, emb_info = load_embeddings(embeddings, featurizer, mc.word_dim, tc.seed)
    torch.manual_seed(tc.seed)
    model = build_model(mc, featurizer, vectors)
    learn = getattr(model, "learn_routes", None)
    if mc.route_memory and learn is not None:
        learn(list(train[0]), dict(train[1]))
    return featurizer, model, emb_info


def _epoch(model: torch.nn.Module, optim: torch.optim.Optimizer, items: Sequence[Item],
           dev_items: Sequence[Item], tc: TrainConfig, mc: ModelConfig, epoch: int,
           progress: bool) -> dict[str, Any]:
    t0, cpu0 = time.perf_counter(), time.process_time()
    seed = tc.seed * 100_003 + epoch
    rng = random.Random(seed)
    gen = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)  # dropout draws from the default generator
    p = tc.sampling_prob(epoch, mc)
    model.train()
    total, count = 0.0, 0
    batches = epoch_batches([(len(it.triplet_ids), len(it.word_ids)) for it in items],
                            tc.batch_size, rng,
                            bucket=tc.bucket)
    bar = tqdm(batches, desc=f"epoch {epoch + 1}", disable=not progress, leave=False,
               dynamic_ncols=True)
    for idx in bar:
        batch = collate([items[i] for i in idx])
        _, loss = model(batch, sampling_prob=p, generator=gen)
        optim.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), tc.grad_clip)
        optim.step()
        total += float(loss.detach()) * len(idx)
        count += len(idx)
        bar.set_postfix(loss=f"{total / count:.3f}")
    bar.close()
    train_s = time.perf_counter() - t0
    scores, _ = evaluate_items(model, dev_items, batch_size=tc.eval_batch_size)
    return {"epoch": epoch + 1, "loss": round(total / max(count, 1), 5), "sampling_prob": p,
            "dev_em": round(scores.em, 3), "dev_gm": round(scores.gm, 3),
            "dev_invalid": round(scores.invalid, 3), "train_seconds": round(train_s, 1),
            "seconds": round(time.perf_counter() - t0, 1),
            "cpu_seconds": round(time.process_time() - cpu0, 1)}


def load_run(run_dir: str | Path, *, unfinished: bool = False) -> RunResult:
    """A finished run's best model, read from its folder alone (no training data needed:
    the map and route memories are buffers of the weights). With ``unfinished``, a run
    still training gives its best epoch so far (its history from ``checkpoint.pt``)."""
    run_dir = Path(run_dir)
    try:
        doc = json.loads((run_dir / "run.json").read_text(encoding="utf-8"))
        mc, tc = ModelConfig.from_dict(doc["model"]), TrainConfig.from_dict(doc["train"])
        featurizer = Featurizer.from_dict(
            json.loads((run_dir / "featurizer.json").read_text(encoding="utf-8")))
    except (OSError, KeyError, ValueError) as err:
        raise RunMismatch(f"{run_dir} is not a training run folder: {err}") from err
    model = build_model(mc, featurizer, None)
    if unfinished and not (run_dir / "done.json").exists() and (run_dir / "best.pt").exists():
        state = torch.load(run_dir / "checkpoint.pt", weights_only=False)["state"]
        model.load_state_dict(torch.load(run_dir / "best.pt", weights_only=True))
        return RunResult(run_dir, model.eval(), featurizer, mc, tc, state["history"],
                         state["best_epoch"], state["best_em"], state["wall"], True)
    if not (run_dir / "done.json").exists() or not (run_dir / "best.pt").exists():
        raise RunMismatch(f"the run in {run_dir} has not finished (no done.json or best.pt)")
    return _load_finished(run_dir, model, featurizer, mc, tc, cached=True)


def _load_finished(run_dir: Path, model: torch.nn.Module, featurizer: Featurizer,
                   mc: ModelConfig, tc: TrainConfig, *, cached: bool) -> RunResult:
    done = json.loads((run_dir / "done.json").read_text(encoding="utf-8"))
    best = run_dir / "best.pt"
    if best.exists():
        model.load_state_dict(torch.load(best, weights_only=True))
    return RunResult(run_dir, model.eval(), featurizer, mc, tc, done["history"],
                     done["best_epoch"], done["best_dev_em"], done["wall_seconds"], cached,
                     done.get("info", {}))
