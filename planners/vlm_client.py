"""A small client for any OpenAI-compatible chat-completions endpoint (stdlib HTTP only).

Configuration comes from :class:`VLMSettings`, by default from the environment:

    SKILLGRAPH_VLM_BASE_URL   e.g. http://localhost:8000/v1 (the endpoint is BASE_URL/chat/completions)
    SKILLGRAPH_VLM_MODEL      e.g. qwen-vl-max, Qwen2.5-VL-7B-Instruct, gpt-4o-mini
    SKILLGRAPH_VLM_API_KEY    sent as "Authorization: Bearer ..."; optional for local servers
    SKILLGRAPH_VLM_TIMEOUT_S  per request (default 20)
    SKILLGRAPH_VLM_RETRIES    extra tries after a timeout, a dropped connection or HTTP 429/5xx (default 2)

The API key is a ``SecretStr``: it is never printed, logged or put in an error message (replies
that echo it back are redacted). Transport failures raise :class:`VLMUnavailable` after the bounded
retries; the caller decides what to fall back on.
"""

from __future__ import annotations

import base64
import json
import logging
import os
import socket
import time
import urllib.error
import urllib.request
from typing import Any

import cv2
import numpy as np
from pydantic import BaseModel, Field, SecretStr, ValidationError

from skillgraph import BackendError

log = logging.getLogger(__name__)
_RETRY_STATUS = {408, 409, 425, 429, 500, 502, 503, 504}


class VLMUnavailable(BackendError):
    """The endpoint could not be reached or refused the request (after the bounded retries)."""


class VLMSettings(BaseModel):
    """Where the VLM is and how long to wait for it."""

    # endpoint
    base_url: str | None = None  # ".../v1"; None: not configured
    model: str = ""
    api_key: SecretStr | None = None
    # patience
    timeout_s: float = Field(default=20.0, gt=0)
    max_retries: int = Field(default=2, ge=0, le=10)
    backoff_s: float = Field(default=0.5, ge=0)  # waits backoff_s * 2**attempt between tries
    # request
    max_tokens: int = Field(default=600, ge=16)
    temperature: float = Field(default=0.0, ge=0, le=2)
    json_mode: bool = (
        False  # send response_format={"type": "json_object"} (not every server has it)
    )

    @classmethod
    def from_env(cls, env: dict[str, str] | None = None) -> VLMSettings:
        """Settings from SKILLGRAPH_VLM_* variables; errors name the variable and what was got."""
        env = os.environ if env is None else env
        raw: dict[str, Any] = {
            "base_url": env.get("SKILLGRAPH_VLM_BASE_URL") or None,
            "model": env.get("SKILLGRAPH_VLM_MODEL", ""),
            "api_key": env.get("SKILLGRAPH_VLM_API_KEY") or None,
        }
        for var, key in (
            ("SKILLGRAPH_VLM_TIMEOUT_S", "timeout_s"),
            ("SKILLGRAPH_VLM_RETRIES", "max_retries"),
        ):
            if env.get(var):
                raw[key] = env[var]
        try:
            return cls.model_validate(raw)
        except ValidationError as e:
            err = e.errors()[0]
            field = str(err["loc"][0])
            var = {
                "timeout_s": "SKILLGRAPH_VLM_TIMEOUT_S",
                "max_retries": "SKILLGRAPH_VLM_RETRIES",
            }.get(field, f"SKILLGRAPH_VLM_{field.upper()}")
            got = "(hidden)" if field == "api_key" else repr(err.get("input"))
            raise BackendError(f"{var}: {err['msg']} (got {got})") from None

    @property
    def configured(self) -> bool:
        return bool(self.base_url and self.model)

    @property
    def endpoint(self) -> str:
        return (self.base_url or "").rstrip("/") + "/chat/completions"


def image_part(
    rgb: np.ndarray, max_side: int | None = None, quality: int = 90, detail: str = "high"
) -> dict:
    """An OpenAI vision message part: the frame as a base64 JPEG data URL."""
    img = rgb
    if max_side and max(rgb.shape[:2]) > max_side:
        s = max_side / max(rgb.shape[:2])
        img = cv2.resize(
            rgb, (round(rgb.shape[1] * s), round(rgb.shape[0] * s)), interpolation=cv2.INTER_AREA
        )
    ok, buf = cv2.imencode(
        ".jpg", np.ascontiguousarray(img[:, :, ::-1]), [cv2.IMWRITE_JPEG_QUALITY, quality]
    )
    if not ok:
        raise BackendError("could not encode the frame as JPEG")
    url = "data:image/jpeg;base64," + base64.b64encode(buf.tobytes()).decode("ascii")
    return {"type": "image_url", "image_url": {"url": url, "detail": detail}}


class ChatClient:
    """POSTs chat-completion requests; returns the reply's text."""

    def __init__(self, settings: VLMSettings):
        self.settings = settings

    def __repr__(self) -> str:  # never the key
        s = self.settings
        return f"ChatClient(endpoint={s.endpoint!r}, model={s.model!r}, key={'set' if s.api_key else 'none'})"

    def _redact(self, text: str) -> str:
        key = self.settings.api_key.get_secret_value() if self.settings.api_key else ""
        return text.replace(key, "***") if key else text

    def chat(self, messages: list[dict]) -> str:
        """The assistant's text for ``messages``.

        Raises:
            VLMUnavailable: not configured, unreachable, timed out or refused, after the retries.

        """
        s = self.settings
        if not s.configured:
            raise VLMUnavailable(
                "no VLM endpoint is configured: set SKILLGRAPH_VLM_BASE_URL and "
                "SKILLGRAPH_VLM_MODEL (and SKILLGRAPH_VLM_API_KEY if it needs one)"
            )
        body: dict[str, Any] = {
            "model": s.model,
            "messages": messages,
            "max_tokens": s.max_tokens,
            "temperature": s.temperature,
        }
        if s.json_mode:
            body["response_format"] = {"type": "json_object"}
        data = json.dumps(body).encode()
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        if s.api_key:
            headers["Authorization"] = "Bearer " + s.api_key.get_secret_value()
        last = ""
        for attempt in range(s.max_retries + 1):
            if attempt:
                time.sleep(s.backoff_s * 2 ** (attempt - 1))
            try:
                req = urllib.request.Request(s.endpoint, data=data, headers=headers, method="POST")
                with urllib.request.urlopen(req, timeout=s.timeout_s) as resp:
                    payload = resp.read()
                return self._text(payload)
            except urllib.error.HTTPError as e:
                snippet = self._redact(e.read(300).decode("utf-8", "replace")).strip()
                last = f"HTTP {e.code} {e.reason}" + (f": {snippet}" if snippet else "")
                if e.code not in _RETRY_STATUS:
                    break
            except TimeoutError:
                last = f"no answer within {s.timeout_s:g} s"
            except urllib.error.URLError as e:
                reason = e.reason
                last = (
                    f"no answer within {s.timeout_s:g} s"
                    if isinstance(reason, TimeoutError | socket.timeout)
                    else f"cannot connect ({self._redact(str(reason))})"
                )
            except (ConnectionError, OSError) as e:
                last = f"connection failed ({self._redact(str(e))})"
            log.info(
                "VLM request %d/%d to %s failed: %s",
                attempt + 1,
                s.max_retries + 1,
                s.endpoint,
                last,
            )
        tries = attempt + 1
        raise VLMUnavailable(
            f"the VLM at {s.endpoint} failed after {tries} tr{'y' if tries == 1 else 'ies'}: {last}"
        )

    def _text(self, payload: bytes) -> str:
        try:
            reply = json.loads(payload)
            content = reply["choices"][0]["message"]["content"]
        except (ValueError, KeyError, IndexError, TypeError):
            raise VLMUnavailable(
                "the VLM endpoint answered something that is not a chat completion: "
                + self._redact(payload[:200].decode("utf-8", "replace"))
            ) from None
        if isinstance(content, list):  # content parts
            content = "".join(p.get("text", "") for p in content if isinstance(p, dict))
        if not isinstance(content, str):
            raise VLMUnavailable("the VLM's message has no text content")
        return content
