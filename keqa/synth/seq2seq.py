"""The paper's baseline: a Bahdanau-attention LSTM encoder-decoder from question words to output
tokens, with no copying and no grammar. As text-to-SQL it writes the answer program token by token
(a phrase it never saw in training can only come out as <unk>); as Blindfold it writes the answer
itself from the question alone.
"""

from __future__ import annotations

import re

import torch
from torch import nn

from keqa.synth.layers import PAD, AttentionDecoder, QuestionEncoder

BOS, EOS = 2, 3
SPECIALS = ["<pad>", "<unk>", "<s>", "</s>"]

_SQL_TOKEN = re.compile(r"'(?:[^']|'')*'|[A-Za-z_][A-Za-z_0-9.]*|\d+|[^\s\w]")


def sql_tokens(sql: str) -> list[str]:
    """A program as the baseline's output tokens: a quoted phrase becomes <q> its words </q>."""
    out = []
    for tok in _SQL_TOKEN.findall(sql):
        if tok.startswith("'"):
            out += ["<q>", *tok[1:-1].replace("''", "'").split(), "</q>"]
        else:
            out.append(tok)
    return out


def sql_text(tokens: list[str]) -> str:
    """The program a token sequence spells, spaced as keqa writes programs (the inverse of
    ``sql_tokens``)."""
    words, phrase = [], None
    for tok in tokens:
        if tok == "<q>":
            phrase = []
        elif tok == "</q>" and phrase is not None:
            words.append("'" + " ".join(phrase).replace("'", "''") + "'")
            phrase = None
        elif phrase is not None:
            phrase.append(tok)
        else:
            words.append(tok)
    out = ""
    for i, word in enumerate(words):
        glued = i == 0 or word in ("(", ")", ",") or words[i - 1] == "("
        out += word if glued else " " + word
    return out


class Seq2Seq(nn.Module):
    def __init__(self, src_vocab: int, tgt_vocab: int, emb: int = 128, hidden: int = 128, attn: int = 64):
        super().__init__()
        self.config = {"src_vocab": src_vocab, "tgt_vocab": tgt_vocab, "emb": emb, "hidden": hidden, "attn": attn}
        enc = 2 * hidden
        self.encoder = QuestionEncoder(src_vocab, emb, hidden)
        self.tgt_embed = nn.Embedding(tgt_vocab, emb, padding_idx=PAD)
        self.decoder = AttentionDecoder(emb, enc, attn)
        self.out = nn.Linear(2 * enc, tgt_vocab)

    def encode(self, words, lengths):
        enc = self.encoder(words, lengths)
        enc.keys = self.decoder.keys(enc.states)
        return enc

    def loss(self, words, lengths, targets):
        """Teacher-forced loss; ``targets`` (batch, steps) end with </s>, padded with <pad>."""
        enc = self.encode(words, lengths)
        prev = torch.cat([torch.full_like(targets[:, :1], BOS), targets[:, :-1]], 1)
        features, _ = self.decoder(self.tgt_embed(prev), enc.start, enc)
        logits = self.out(features)
        return nn.functional.cross_entropy(logits.flatten(0, 1), targets.flatten(), ignore_index=PAD)

    @torch.no_grad()
    def decode(self, words, lengths, max_steps: int = 200) -> list[list[int]]:
        enc = self.encode(words, lengths)
        state = enc.start
        batch = words.shape[0]
        prev = torch.full((batch, 1), BOS, dtype=torch.long)
        out = [[] for _ in range(batch)]
        done = [False] * batch
        for _ in range(max_steps):
            features, state = self.decoder(self.tgt_embed(prev), state, enc)
            prev = self.out(features).argmax(-1)
            for b in range(batch):
                if not done[b]:
                    token = prev[b, 0].item()
                    done[b] = token == EOS
                    if not done[b]:
                        out[b].append(token)
            if all(done):
                break
        return out
