"""Training the text-to-SQL models (and Blindfold) on the dataset's train split, seeded.

    keqa train synth [--model pointer|baseline|blindfold] [--epochs N] [--seed S]

Examples come from keqa.dataset_questions (both subsets' train splits: one model serves both).
A checkpoint holds the model's kind, its configuration, its weights, its vocabularies and how it
was made (seed, epochs, examples, wall time), so ``load`` rebuilds it with nothing else.
"""

from __future__ import annotations

import random
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import torch
from tqdm import tqdm

from keqa.errors import BadInput, KeqaError
from keqa.paths import keqa_home
from keqa.synth.actions import target_of, tokenize
from keqa.synth.layers import PAD, UNK
from keqa.synth.pointer import PointerProgramModel, target_tensors
from keqa.synth.seq2seq import EOS, SPECIALS, Seq2Seq, sql_tokens

MODELS = ("pointer", "baseline", "blindfold")
SHIPPED = Path(__file__).parent / "checkpoints"   # the trained models that come with the package


def trained_path(kind: str) -> Path:
    """Where ``keqa train synth`` writes a model: under keqa's home."""
    return keqa_home() / "models" / f"{kind}.pt"


def checkpoint_path(kind: str) -> Path:
    """The model keqa uses: the user's own trained one if there is one, else the shipped one."""
    own = trained_path(kind)
    return own if own.is_file() else SHIPPED / f"{kind}.pt"
WORD_DROPOUT = 0.1       # training words hidden as <unk>: the pointer learns to copy what it never saw
AUGMENTED = 0.5          # of the pointer's training questions each epoch, said anew (keqa.synth.augment)

@dataclass
class Example:
    question_id: str
    subset: str
    split: str
    room: str
    qtype: str
    question: str
    answer_sql: str
    plan_sql: str
    answer: object
    answer_text: str

def load_examples(conn, split: str, subsets=("keqa", "extension"), first_per_room: bool = False) -> list[Example]:
    rows = conn.execute(
        """SELECT question_id, subset, split, room_id, qtype, question, answer_sql, plan_sql, answer, answer_text
             FROM keqa.dataset_questions WHERE split = %s AND subset = ANY(%s)
            ORDER BY subset, room_id, question_id""", (split, list(subsets))).fetchall()
    examples = [Example(*r) for r in rows]
    if first_per_room:
        seen, first = set(), []
        for e in examples:
            if (e.subset, e.room) not in seen:
                seen.add((e.subset, e.room))
                first.append(e)
        examples = first
    return examples

class Vocabulary:
    def __init__(self, words: list[str]):
        self.words = list(words)
        self.ids = {w: i for i, w in enumerate(self.words)}

    @classmethod
    def build(cls, sequences, specials=("<pad>", "<unk>")) -> "Vocabulary":
        counts = Counter(w for seq in sequences for w in seq)
        return cls(list(specials) + sorted(w for w in counts if w not in specials))

    def encode(self, seq: list[str]) -> list[int]:
        return [self.ids.get(w, UNK) for w in seq]

    def __len__(self):
        return len(self.words)

def question_words(question: str) -> list[str]:
    return [t.lower() for t in tokenize(question)]

def padded(seqs: list[list[int]], fill: int = PAD) -> torch.Tensor:
    width = max(len(s) for s in seqs)
    return torch.tensor([s + [fill] * (width - len(s)) for s in seqs], dtype=torch.long)

def batch_words(vocab: Vocabulary, questions: list[str], dropout: float = 0.0, rng=None):
    seqs = []
    for q in questions:
        ids = vocab.encode(question_words(q))
        if dropout:
            ids = [UNK if rng.random() < dropout else i for i in ids]
        seqs.append(ids)
    return padded(seqs), torch.tensor([len(s) for s in seqs])

@dataclass
class Checkpoint:
    kind: str
    model: torch.nn.Module
    vocab: Vocabulary
    target_vocab: Vocabulary | None = None
    made: dict = field(default_factory=dict)

    def save(self, path: Path) -> Path:
        path.parent.mkdir(parents=True, exist_ok=True)
        # Half precision on disk: half the size, and the shipped weights are the ones measured.
        state = {k: v.half() if v.is_floating_point() else v for k, v in self.model.state_dict().items()}
        torch.save({"kind": self.kind, "config": self.model.config, "state": state,
                    "vocab": self.vocab.words, "target_vocab": self.target_vocab.words if self.target_vocab else None,
                    "made": self.made}, path)
        return path

def load(path: Path) -> Checkpoint:
    if not path.is_file():
        raise BadInput(f"no trained model at {path}", hint="train one with `keqa train synth`")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
        model = PointerProgramModel(**data["config"]) if data["kind"] == "pointer" else Seq2Seq(**data["config"])
        model.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in data["state"].items()})
    except Exception as err:  # a truncated or foreign file
        raise KeqaError(f"{path} is not a keqa model checkpoint ({type(err).__name__}: {err})") from None
    model.eval()
    target = Vocabulary(data["target_vocab"]) if data["target_vocab"] else None
    return Checkpoint(data["kind"], model, Vocabulary(data["vocab"]), target, data["made"])

def _batches(n: int, size: int, rng: random.Random, lengths: list[int]) -> list[list[int]]:
    """Batches of similar length (less padding), in a shuffled order."""
    order = sorted(range(n), key=lambda i: (lengths[i], rng.random()))
    batches = [order[i:i + size] for i in range(0, n, size)]
    rng.shuffle(batches)
    return batches

def _said_again(examples: list[Example], parsed: list[tuple], augmenter, rng: random.Random) -> list[tuple[str, tuple]]:
    """Per example (question, target tensors): as the dataset says it, or a share said anew.
    ``parsed`` holds each example's (tokens, actions) as keqa.synth.actions.target_of reads them."""
    out = []
    for e, (tokens, decoded) in zip(examples, parsed):
        question = e.question
        if augmenter is not None and rng.random() < AUGMENTED:
            again = augmenter.say(tokens, decoded, rng)
            if again is not None:
                question, decoded = again
        out.append((question, target_tensors(decoded)))
    return out


def train(conn, kind: str = "pointer", epochs: int | None = None, seed: int = 0, batch_size: int = 128,
          limit: int | None = None, progress: bool = True) -> Checkpoint:
    if kind not in MODELS:
        raise BadInput(f"unknown model {kind!r}", hint=", ".join(MODELS))
    examples = load_examples(conn, "train")
    if not examples:
        raise BadInput("the database has no training questions", hint="run `keqa dataset generate` first")
    augmenter = None
    if kind == "pointer":
        from keqa.synth.augment import Augmenter
        augmenter = Augmenter(dict(conn.execute("SELECT category, label FROM keqa.object_categories")))
    return train_on(examples, kind, epochs, seed, batch_size, limit, progress, augmenter)


def train_on(examples: list[Example], kind: str = "pointer", epochs: int | None = None, seed: int = 0,
             batch_size: int = 128, limit: int | None = None, progress: bool = True, augmenter=None) -> Checkpoint:
    """Train on these examples; the same examples and seed give the same weights. With an
    ``augmenter`` (keqa.synth.augment.Augmenter), the pointer model sees a share of each
    epoch's questions said another way."""
    torch.manual_seed(seed)
    rng = random.Random(seed)
    examples = list(examples)
    rng.shuffle(examples)
    examples = examples[:limit] if limit else examples
    t0, cpu0 = time.perf_counter(), time.process_time()
    if kind == "pointer":
        readable = [(e, t) for e in examples if (t := target_of(e.question, e.answer_sql)) is not None]
        examples, parsed = [e for e, _ in readable], [t for _, t in readable]
        said = _said_again(examples, parsed, augmenter, rng)          # the first epoch's questions
        # The vocabulary knows the first epoch's new words too; later ones' are <unk>, as a user's may be.
        vocab = Vocabulary.build(question_words(q) for q, _ in said)
        model, target_vocab = PointerProgramModel(len(vocab)), None
        epochs = epochs or 6
    else:
        vocab = Vocabulary.build(question_words(e.question) for e in examples)
        outputs = [sql_tokens(e.answer_sql) if kind == "baseline" else e.answer_text.lower().split()
                   for e in examples]
        target_vocab = Vocabulary.build(outputs, specials=SPECIALS)
        targets = [target_vocab.encode(o) + [EOS] for o in outputs]
        lengths = [len(t) for t in targets]
        model = Seq2Seq(len(vocab), len(target_vocab))
        epochs = epochs or 2   # the baseline decodes ~50 SQL tokens a program: 2 epochs fit the 30-minute budget
    optimiser = torch.optim.Adam(model.parameters(), lr=2e-3)
    model.train()
    steps = 0
    for epoch in range(epochs):
        if kind == "pointer" and epoch and augmenter is not None:
            said = _said_again(examples, parsed, augmenter, rng)      # said anew each epoch
        if kind == "pointer":   # the encoder runs over the question's words, the decoder over the program's steps
            lengths = [len(tokenize(q)) + len(t[0]) for q, t in said]
        batches = _batches(len(examples), batch_size, rng, lengths)
        bar = tqdm(batches, desc=f"{kind} epoch {epoch + 1}/{epochs}", unit=" batches", disable=not progress)
        total = 0.0
        for batch in bar:
            if kind == "pointer":
                pairs = [said[i] for i in batch]
                words, word_lengths = batch_words(vocab, [q for q, _ in pairs], WORD_DROPOUT, rng)
                kinds = padded([t[0] for _, t in pairs], fill=-1)
                values = padded([t[1] for _, t in pairs], fill=0)
                loss = model.loss(words, word_lengths, kinds, values)
            else:
                words, word_lengths = batch_words(vocab, [examples[i].question for i in batch], WORD_DROPOUT, rng)
                loss = model.loss(words, word_lengths, padded([targets[i] for i in batch]))
            optimiser.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0)
            optimiser.step()
            steps += 1
            total += loss.item()
            bar.set_postfix(loss=f"{total / (bar.n + 1):.4f}")
        bar.close()
        for group in optimiser.param_groups:   # a gentle decay: the last epochs settle
            group["lr"] *= 0.7
    model.eval()
    made = {"seed": seed, "epochs": epochs, "examples": len(examples), "batch_size": batch_size,
            "augmented": AUGMENTED if augmenter else 0.0,
            "seconds": round(time.perf_counter() - t0, 1), "threads": torch.get_num_threads(),
            # CPU time too: on a machine busy with other work, wall time says little of the training's cost
            "cpu_seconds": round(time.process_time() - cpu0, 1)}
    return Checkpoint(kind, model, vocab, target_vocab, made)
