"""The parts both our model and the paper's baseline are made of: the question encoder and an
attention LSTM decoder with additive (Bahdanau) attention.

The decoder attends from its current state and adds the context to what its output layers read,
rather than feeding it back into the recurrence; so in training (teacher forcing) the recurrence
over a whole batch of programs is one LSTM call and the attention one batched product, which is
what lets the models train on 2 CPU cores in minutes.
"""

from __future__ import annotations

import torch
from torch import nn

PAD, UNK = 0, 1


class Additive(nn.Module):
    """Bahdanau attention scores of queries (batch, steps, q) against encoder states (batch, positions)."""

    def __init__(self, query: int, enc: int, dim: int):
        super().__init__()
        self.q, self.k, self.v = nn.Linear(query, dim), nn.Linear(enc, dim, bias=False), nn.Linear(dim, 1, bias=False)

    def forward(self, query, keys_proj, mask):
        scores = self.v(torch.tanh(keys_proj.unsqueeze(1) + self.q(query).unsqueeze(2))).squeeze(-1)
        return scores.masked_fill(~mask.unsqueeze(1), float("-inf"))


class Bilinear(nn.Module):
    """Multiplicative (Luong) scores, one batched product: cheaper than Additive on long batches."""

    def __init__(self, query: int, enc: int, dim: int):
        super().__init__()
        self.q, self.k = nn.Linear(query, dim), nn.Linear(enc, dim, bias=False)

    def forward(self, query, keys_proj, mask):
        scores = torch.bmm(self.q(query), keys_proj.transpose(1, 2))
        return scores.masked_fill(~mask.unsqueeze(1), float("-inf"))


class Encoded:
    """The encoder's states of a batch, their padding mask, and the decoder's initial state."""

    def __init__(self, states, mask, start):
        self.states, self.mask, self.start = states, mask, start


class QuestionEncoder(nn.Module):
    """Word embeddings and a bidirectional LSTM; the decoder starts from their mean."""

    def __init__(self, vocab_size: int, emb: int, hidden: int):
        super().__init__()
        self.embed = nn.Embedding(vocab_size, emb, padding_idx=PAD)
        self.lstm = nn.LSTM(emb, hidden, batch_first=True, bidirectional=True)
        self.bridge = nn.Linear(2 * hidden, 2 * hidden)

    def forward(self, words, lengths) -> Encoded:
        mask = words != PAD
        packed = nn.utils.rnn.pack_padded_sequence(self.embed(words), lengths.cpu(), batch_first=True,
                                                   enforce_sorted=False)
        states, _ = self.lstm(packed)
        states, _ = nn.utils.rnn.pad_packed_sequence(states, batch_first=True, total_length=words.shape[1])
        summary = (states * mask.unsqueeze(-1)).sum(1) / lengths.unsqueeze(-1)
        h = torch.tanh(self.bridge(summary)).unsqueeze(0)
        return Encoded(states, mask, (h, torch.zeros_like(h)))


class AttentionDecoder(nn.Module):
    """An LSTM over the decoder's inputs (batch, steps, inp), then attention from each state.
    Returns the features [state; context] (batch, steps, 2 enc) and the recurrent state.
    ``enc.keys`` must hold ``self.keys(enc.states)``, projected once per batch."""

    def __init__(self, inp: int, enc: int, attn: int, scores: type = Additive):
        super().__init__()
        self.lstm = nn.LSTM(inp, enc, batch_first=True)
        self.attention = scores(enc, enc, attn)
        self.keys = self.attention.k

    def forward(self, inputs, state, enc: Encoded):
        h, state = self.lstm(inputs, state)
        weights = torch.softmax(self.attention(h, enc.keys, enc.mask), dim=-1)
        return torch.cat([h, torch.bmm(weights, enc.states)], -1), state
