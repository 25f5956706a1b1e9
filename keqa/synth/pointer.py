"""Our model: an attention encoder-decoder that decodes the program grammar's actions and copies
the phrases it quotes from the question with a pointer.

The encoder is a bidirectional LSTM over the question's words (lower-cased; a word the training
questions never had is <unk>, and training hides 10% of the words the same way so that the
decoder learns to find a phrase by where it stands, not by knowing it: an unseen "store binary
information" is copied, not guessed). The decoder is an LSTM with Bahdanau attention; at every
step the grammar (keqa.synth.actions.ProgramState) says what may come next: one of the actions it
allows, or a copied span, whose start and end the pointer chooses among the question's tokens.
Whatever the weights, only a well-formed program can come out.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import torch
from torch import nn

from keqa.synth.actions import ACTIONS, MAX_SPAN, SPAN, Decoded, ProgramState
from keqa.synth.layers import AttentionDecoder, Bilinear, Encoded, QuestionEncoder

ACTION_ID = {a: i for i, a in enumerate(ACTIONS)}
# Decoder inputs: the actions, and two for "a span started" / "a span ended" (their token's state is added).
START_IN, END_IN, BOS_IN = len(ACTIONS), len(ACTIONS) + 1, len(ACTIONS) + 2


class PointerProgramModel(nn.Module):
    def __init__(self, vocab_size: int, emb: int = 128, hidden: int = 128, attn: int = 64):
        super().__init__()
        self.config = {"vocab_size": vocab_size, "emb": emb, "hidden": hidden, "attn": attn}
        enc = 2 * hidden
        self.encoder = QuestionEncoder(vocab_size, emb, hidden)
        self.action_embed = nn.Embedding(len(ACTIONS) + 3, emb)
        self.copy_in = nn.Linear(enc, emb)
        self.decoder = AttentionDecoder(emb, enc, attn, scores=Bilinear)
        self.out = nn.Linear(2 * enc, len(ACTIONS))
        self.start_pointer = Bilinear(2 * enc, enc, attn)
        self.end_pointer = Bilinear(2 * enc + enc, enc, attn)

    def encode(self, words, lengths) -> Encoded:
        enc = self.encoder(words, lengths)
        # keys of the attention and of both pointers, projected once per question
        enc.keys = self.decoder.keys(enc.states)
        enc.start_keys = self.start_pointer.k(enc.states)
        enc.end_keys = self.end_pointer.k(enc.states)
        return enc

    def _token_states(self, enc: Encoded, positions):
        """The encoder states at positions (batch, steps), clamped into the question."""
        index = positions.clamp(min=0, max=enc.states.shape[1] - 1)
        return torch.gather(enc.states, 1, index.unsqueeze(-1).expand(-1, -1, enc.states.shape[-1]))

    def inputs(self, kinds, values, enc: Encoded):
        """Decoder inputs (batch, steps, emb) after an action (kind 0), a span's start (1) or end (2),
        or at the beginning (-1): the step's embedding, plus the copied token's state after a span step."""
        ids = torch.where(kinds == 0, values, torch.where(kinds == 1, START_IN, END_IN))
        ids = torch.where(kinds < 0, BOS_IN, ids)
        copied = self.copy_in(self._token_states(enc, values)) * (kinds > 0).unsqueeze(-1).float()
        return self.action_embed(ids) + copied

    def start_scores(self, features, enc: Encoded):
        return self.start_pointer(features, enc.start_keys, enc.mask)

    def end_scores(self, features, starts, enc: Encoded):
        """Scores of each end position, given each step's span start (batch, steps)."""
        query = torch.cat([features, self._token_states(enc, starts)], -1)
        scores = self.end_pointer(query, enc.end_keys, enc.mask)
        pos = torch.arange(enc.states.shape[1]).view(1, 1, -1)
        first = starts.unsqueeze(-1)
        return scores.masked_fill((pos < first) | (pos >= first + MAX_SPAN), float("-inf"))

    # -- training ---------------------------------------------------------------------------------

    def loss(self, words, lengths, kinds, values):
        """Teacher-forced loss. ``kinds``/``values`` (batch, steps): 0 an action id, 1 a span's
        start position, 2 its end position, -1 padding."""
        enc = self.encode(words, lengths)
        begin = torch.full_like(kinds[:, :1], -1)
        prev_kinds = torch.cat([begin, kinds[:, :-1]], 1)
        prev_values = torch.cat([torch.zeros_like(begin), values[:, :-1]], 1)
        features, _ = self.decoder(self.inputs(prev_kinds, prev_values, enc), enc.start, enc)
        ce = nn.functional.cross_entropy
        total = 0.0
        for kind, scores in ((0, lambda: self.out(features)), (1, lambda: self.start_scores(features, enc)),
                             (2, lambda: self.end_scores(features, prev_values, enc))):
            sel = kinds == kind
            if sel.any():
                total = total + ce(scores()[sel], values[sel], reduction="sum")
        return total / (kinds >= 0).sum()

    # -- decoding ---------------------------------------------------------------------------------

    @torch.no_grad()
    def decode(self, words, lengths, max_steps: int = 64) -> list[Decoded | None]:
        """Greedy decoding under the grammar, a batch at a time; None where no program finished."""
        enc = self.encode(words, lengths)
        state = enc.start
        batch = words.shape[0]
        grammar = [ProgramState() for _ in range(batch)]
        out = [Decoded() for _ in range(batch)]
        pending_start = [None] * batch
        prev_kind = torch.full((batch, 1), -1, dtype=torch.long)
        prev_value = torch.zeros((batch, 1), dtype=torch.long)
        for _ in range(max_steps):
            if all(g.done for g in grammar):
                break
            features, state = self.decoder(self.inputs(prev_kind, prev_value, enc), state, enc)
            logits = self.out(features)[:, 0]
            start_p, starts = torch.softmax(self.start_scores(features, enc)[:, 0], -1).max(-1)
            end_p, ends = torch.softmax(self.end_scores(features, prev_value, enc)[:, 0], -1).max(-1)
            kinds, values = [], []
            for b, g in enumerate(grammar):
                if g.done:
                    kinds.append(prev_kind[b, 0].item())
                    values.append(prev_value[b, 0].item())
                    continue
                if pending_start[b] is not None:                   # the end of the span begun last step
                    end = int(ends[b])
                    out[b].confidence = min(out[b].confidence, float(end_p[b]))
                    out[b].spans.append((pending_start[b], end))
                    pending_start[b] = None
                    g.push(SPAN)
                    out[b].actions.append(SPAN)
                    kinds.append(2)
                    values.append(end)
                    continue
                allowed = g.allowed()
                if allowed == (SPAN,):
                    pending_start[b] = int(starts[b])
                    out[b].confidence = min(out[b].confidence, float(start_p[b]))
                    kinds.append(1)
                    values.append(pending_start[b])
                    continue
                ids = [ACTION_ID[a] for a in allowed]
                probs = torch.softmax(logits[b, ids], -1)     # over what the grammar allows here
                best = ids[int(probs.argmax())]
                out[b].confidence = min(out[b].confidence, float(probs.max()))
                g.push(ACTIONS[best])
                out[b].actions.append(ACTIONS[best])
                kinds.append(0)
                values.append(best)
            prev_kind = torch.tensor(kinds).unsqueeze(1)
            prev_value = torch.tensor(values).unsqueeze(1)
        return [d if g.done else None for d, g in zip(out, grammar)]


@dataclass
class _Hypothesis:
    """A partial program in the beam: its log-probability, grammar state and the last step's input."""

    logp: float
    grammar: ProgramState
    decoded: Decoded
    state: int                       # its row in the beam's recurrent state
    kind: int = -1                   # the last step: -1 none yet, 0 an action, 1 a span start, 2 a span end
    value: int = 0
    pending_start: int | None = None
    steps: list = field(default_factory=list)

    def extend(self, logp: float, p: float, kind: int, value: int) -> "_Hypothesis":
        h = _Hypothesis(self.logp + logp, copy.copy(self.grammar), Decoded(list(self.decoded.actions),
                        list(self.decoded.spans), min(self.decoded.confidence, p)), self.state, kind, value,
                        self.pending_start)
        if kind == 1:
            h.pending_start = value
        elif kind == 2:
            h.decoded.spans.append((h.pending_start, value))
            h.pending_start = None
            h.grammar.push(SPAN)
            h.decoded.actions.append(SPAN)
        else:
            h.grammar.push(ACTIONS[value])
            h.decoded.actions.append(ACTIONS[value])
        return h


@torch.no_grad()
def beam_decode(model: PointerProgramModel, words, lengths, width: int = 4, max_steps: int = 64) -> list[Decoded | None]:
    """Beam search under the grammar, one question at a time: the most probable well-formed program
    (sum of log-probabilities over its steps: actions, span starts and ends), where greedy decoding
    can be led off by one early step. ``width`` 1 is greedy decoding."""
    out = []
    for b in range(words.shape[0]):
        n = int(lengths[b])
        enc = model.encode(words[b:b + 1, :n], lengths[b:b + 1])
        beam = [_Hypothesis(0.0, ProgramState(), Decoded(), 0)]
        state = enc.start
        for _ in range(max_steps):
            if all(h.grammar.done for h in beam):
                break
            live = [h for h in beam if not h.grammar.done]
            rows = torch.tensor([h.state for h in live])
            kinds = torch.tensor([[h.kind] for h in live])
            values = torch.tensor([[h.value] for h in live])
            k = len(live)
            expanded = _expand(enc, k)
            features, (hs, cs) = model.decoder(model.inputs(kinds, values, expanded),
                                               (state[0][:, rows], state[1][:, rows]), expanded)
            actions = torch.log_softmax(model.out(features)[:, 0], -1)
            starts = torch.log_softmax(model.start_scores(features, expanded)[:, 0], -1)
            ends = torch.log_softmax(model.end_scores(features, values, expanded)[:, 0], -1)
            candidates = [h for h in beam if h.grammar.done]
            for i, h in enumerate(live):
                h.state = i
                if h.pending_start is not None:
                    scores, kind = ends[i], 2
                    options = range(h.pending_start, min(n, h.pending_start + MAX_SPAN))
                elif h.grammar.allowed() == (SPAN,):
                    scores, kind = starts[i], 1
                    options = range(n)
                else:
                    ids = [ACTION_ID[a] for a in h.grammar.allowed()]
                    local = torch.log_softmax(actions[i, ids], -1)   # over what the grammar allows here
                    for j, a in enumerate(ids):
                        candidates.append(h.extend(float(local[j]), float(local[j].exp()), 0, a))
                    continue
                best = sorted(options, key=lambda t: -float(scores[t]))[:width]
                for t in best:
                    candidates.append(h.extend(float(scores[t]), float(scores[t].exp()), kind, t))
            beam = sorted(candidates, key=lambda h: -h.logp)[:width]
            state = (hs, cs)
        done = [h for h in beam if h.grammar.done]
        out.append(max(done, key=lambda h: h.logp).decoded if done else None)
    return out


def _expand(enc: Encoded, k: int) -> Encoded:
    """One question's encoding repeated for the k hypotheses of its beam."""
    e = Encoded(enc.states.expand(k, -1, -1), enc.mask.expand(k, -1), None)
    e.keys, e.start_keys, e.end_keys = (t.expand(k, -1, -1) for t in (enc.keys, enc.start_keys, enc.end_keys))
    return e


def target_tensors(decoded: Decoded) -> tuple[list[int], list[int]]:
    """The (kinds, values) a decoded program is trained as: a span is a start step and an end step."""
    kinds, values = [], []
    spans = iter(decoded.spans)
    for a in decoded.actions:
        if a == SPAN:
            start, end = next(spans)
            kinds += [1, 2]
            values += [start, end]
        else:
            kinds.append(0)
            values.append(ACTION_ID[a])
    return kinds, values
