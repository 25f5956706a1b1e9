"""The blind check: can the words of a question alone tell its answer?

    python bench/bench_blind.py [--subset keqa] [--json]      (needs `pip install '.[bench]'`)

Per question type, a bag-of-words (unigrams and bigrams) logistic regression is trained on the
train split's question texts and answers and scored on the test split, beside the per-type answer
prior (always the most frequent train answer). A balanced dataset leaves the words nothing to
tell: the issue's bar is no more than 3 points above the prior for any type. (Enumerating
answers are whole lists; the classifier learns the 300 most frequent of the train split.)
"""

from __future__ import annotations

import argparse
import json
from collections import Counter

from keqa.dataset.trees import QUESTION_TYPES
from keqa.db import connect


def main() -> None:
    from sklearn.feature_extraction.text import CountVectorizer
    from sklearn.linear_model import LogisticRegression

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--subset", default="keqa", choices=("keqa", "extension"))
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with connect() as conn:
        rows = conn.execute("SELECT split, qtype, question, answer_text FROM keqa.dataset_questions "
                            "WHERE subset = %s ORDER BY room_id, question_id", (args.subset,)).fetchall()
    results = {}
    for qtype in QUESTION_TYPES:
        train = [(q, a) for s, t, q, a in rows if s == "train" and t == qtype]
        test = [(q, a) for s, t, q, a in rows if s == "test" and t == qtype]
        if not train or not test:
            continue
        frequent = Counter(a for _, a in train)
        prior_answer = frequent.most_common(1)[0][0]
        # Enumerating answers are lists, thousands of them: the classifier learns the 300 most
        # frequent (the rest could hardly be guessed anyway), which keeps it to minutes.
        keep = {a for a, _ in frequent.most_common(300)}
        train = [(q, a if a in keep else "<rare>") for q, a in train]
        prior = sum(a == prior_answer for _, a in test) / len(test)
        vectorizer = CountVectorizer(ngram_range=(1, 2), min_df=2)
        x_train = vectorizer.fit_transform([q for q, _ in train])
        model = LogisticRegression(max_iter=2000).fit(x_train, [a for _, a in train])
        predicted = model.predict(vectorizer.transform([q for q, _ in test]))
        blind = sum(p == a for p, (_, a) in zip(predicted, test)) / len(test)
        results[qtype] = {"prior": round(100 * prior, 1), "blind": round(100 * blind, 1),
                          "above_prior": round(100 * (blind - prior), 1), "train": len(train), "test": len(test)}
    if args.json:
        print(json.dumps(results, indent=2))
        return
    print(f"{args.subset}: bag-of-words logistic regression on question text alone (test accuracy, %)")
    for qtype, r in results.items():
        verdict = "ok" if r["above_prior"] <= 3 else "ABOVE THE BAR"
        print(f"  {qtype:<12} prior {r['prior']:5.1f}  blind {r['blind']:5.1f}  ({r['above_prior']:+.1f}) {verdict}")


if __name__ == "__main__":
    main()
