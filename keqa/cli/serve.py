"""``keqa serve``: a resident keqa that `keqa ask` talks to (keqa/serve.py says how)."""

from __future__ import annotations

import traceback
from contextlib import nullcontext

import typer

from keqa.errors import KeqaError


def serve() -> None:
    """Keep the model loaded and answer `keqa ask` over a socket in keqa's home, until Ctrl-C.

    It answers on ground-truth graphs (--explore and --graph memory work alone). Without it, `keqa ask`
    works alone and loads the model itself."""
    import psycopg

    from keqa import serve as serving
    from keqa.cli.ask import ground_truth_answer
    from keqa.db.connection import open_connection
    from keqa.synth.synthesizer import BEAM, Synthesizer
    from keqa.synth.train import checkpoint_path

    models: dict[int, tuple[int, Synthesizer]] = {}
    state: dict = {"conn": None}

    def model(beam: int) -> Synthesizer:
        stamp = checkpoint_path("pointer").stat().st_mtime_ns   # a retrained model is loaded again
        if beam not in models or models[beam][0] != stamp:
            models[beam] = (stamp, Synthesizer.load("pointer", beam=beam))
        return models[beam][1]

    def connection():
        if state["conn"] is None or state["conn"].closed:
            state["conn"] = open_connection(autocommit=True)   # each program sees what is committed
        return nullcontext(state["conn"])

    def handle(message: dict) -> dict:
        question, scene, beam = message.get("question"), message.get("scene"), message.get("beam") or BEAM
        if not isinstance(question, str) or not isinstance(scene, str) or not isinstance(beam, int) \
                or isinstance(beam, bool) or not 1 <= beam <= 16:
            return {"unserved": "a request holds a question, a scene and a beam width of 1 to 16"}
        try:
            return {"answer": ground_truth_answer(model(beam), question, scene, connection)}
        except KeqaError as err:
            return serving.error_reply(err)
        except psycopg.OperationalError:   # the connection went away: a new one next time; ask works alone
            state["conn"] = None
            return {"unserved": "the server lost its database connection"}
        except Exception:   # a bug of the server's own: said here, and ask works alone
            traceback.print_exc()
            return {"unserved": "the server failed"}

    sock, path = serving.listen()
    try:
        connection()
        model(BEAM)
    except BaseException:
        sock.close()
        path.unlink(missing_ok=True)
        raise
    typer.echo(f"keqa serves questions on {path}; Ctrl-C stops it")
    serving.serve(sock, path, handle)
