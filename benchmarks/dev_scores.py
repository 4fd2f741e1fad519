"""Every committed model scored on dev again, beside the dev EM its metrics.json recorded.

    .venv/bin/python benchmarks/dev_scores.py            # eager torch, and ONNX for edge pointers

A check that a change to the code left every model's plans as they were: the stored
figure came from the code that trained the model; the new ones from the code of today,
eager torch and (for edge pointers) the ONNX Runtime engine the service runs.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from app.data.dataset import DEFAULT_DATA_DIR, load_split  # noqa: E402
from app.translator.api import Translator  # noqa: E402
from app.translator.evaluate import evaluate_items  # noqa: E402
from app.translator.metrics import CorpusItem, score_corpus  # noqa: E402
from app.translator.plans import PlanJob  # noqa: E402


def folders() -> list[Path]:
    store = ROOT / "model_store"
    found = [p for p in sorted(store.iterdir()) if (p / "metrics.json").is_file()]
    return found + sorted(p for p in (store / "table3").iterdir() if (p / "metrics.json").is_file())


def dev_em(translator: Translator, examples: list, maps: dict) -> float:
    rows = []
    for i in range(0, len(examples), 64):
        chunk = examples[i: i + 64]
        results = translator.plan_batch([PlanJob(maps[ex.map_id], ex.start, ex.instruction)
                                         for ex in chunk])
        rows += [CorpusItem(tuple(r.behaviors), tuple(ex.behaviors), frozenset([r.goal]),
                            ex.goal, not any("cannot run" in w for w in r.warnings))
                 for r, ex in zip(results, chunk, strict=True)]
    return score_corpus(rows).em


def main() -> None:
    examples, maps = load_split(DEFAULT_DATA_DIR, "dev")
    print(f"{'model':<34} {'stored EM':>9} {'eager EM':>9} {'onnx EM':>9}")
    for folder in folders():
        stored = json.loads((folder / "metrics.json").read_text())["dev"]["EM"]
        eager = Translator.load(folder)
        scores, _ = evaluate_items(eager.model, eager.featurizer.items(examples, maps))
        onnx = (f"{dev_em(Translator.load(folder, compiled=True), examples, maps):9.2f}"
                if eager.edge_model is not None else f"{'-':>9}")
        print(f"{folder.relative_to(ROOT / 'model_store')!s:<34} {stored:9.2f} "
              f"{scores.em:9.2f} {onnx}", flush=True)


if __name__ == "__main__":
    main()
