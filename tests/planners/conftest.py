"""A chat-completions server on loopback that replays scripted replies, and rendered scenes."""

from __future__ import annotations

import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest


class ChatServer:
    """Speaks POST /v1/chat/completions; each request takes the next scripted reply.

    A reply is a dict: ``{"content": str}`` (a completion), ``{"status": int, "body": str}`` (an HTTP
    error), and either may carry ``"sleep": seconds`` (answer late).
    """

    def __init__(self):
        self.replies: list[dict] = []
        self.requests: list[dict] = []
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):  # quiet
                pass

            def do_POST(self):
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                server.requests.append(
                    {"path": self.path, "headers": dict(self.headers), "body": body}
                )
                reply = (
                    server.replies.pop(0)
                    if server.replies
                    else {"status": 500, "body": "no reply left"}
                )
                time.sleep(reply.get("sleep", 0))
                try:
                    if "status" in reply:
                        data = reply.get("body", "").encode()
                        self.send_response(reply["status"])
                    else:
                        data = json.dumps(
                            {
                                "id": "x",
                                "object": "chat.completion",
                                "choices": [
                                    {
                                        "index": 0,
                                        "finish_reason": "stop",
                                        "message": {
                                            "role": "assistant",
                                            "content": reply["content"],
                                        },
                                    }
                                ],
                            }
                        ).encode()
                        self.send_response(200)
                        self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(data)))
                    self.end_headers()
                    self.wfile.write(data)
                except (
                    BrokenPipeError,
                    ConnectionResetError,
                ):  # the client gave up (a timeout test)
                    pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.thread = threading.Thread(
            target=self.httpd.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True
        )
        self.thread.start()

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"

    def close(self):
        self.httpd.shutdown()
        self.httpd.server_close()


@pytest.fixture
def chat_server():
    s = ChatServer()
    yield s
    s.close()


@pytest.fixture(scope="session")
def bar_scene():
    """Labelled train scene 0 (rendered once): fanta, sprite, crushed coke, tissue, bottle, cup, hand."""
    from skillgraph_planners.scenes import render_labelled

    from skillgraph.registry import load_robot

    return render_labelled(0, load_robot("humanoid"))
