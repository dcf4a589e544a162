"""Escaping by context, and the Content-Security-Policy of the lab's pages.

There are exactly two ways to put a value that is not plain text into a page:

* ``{{ value|json_script }}`` inside ``<script type="application/json">…</script>``: JSON with
  ``<``, ``>``, ``&``, U+2028 and U+2029 written as ``\\uXXXX`` escapes, so neither ``</script>``
  nor ``<!--<script>`` (which would put the HTML parser in its "double escaped" state and eat the
  rest of the page) can appear in the element. It returns markup, so no ``|safe`` is needed.
* ``{{ value|tojson }}`` anywhere else (attribute values, text): the JSON text as a *plain
  string*, which Jinja's autoescape then escapes for HTML like any other string (``"`` becomes
  ``&#34;``). Jinja's own ``tojson`` returns markup that is NOT safe in a double-quoted
  attribute, so it is replaced here (issue 15: a ``sim`` value with ``"`` and
  ``autofocus onfocus=…`` ran script in an admin's browser).

Every HTML response carries a strict CSP (``policy(nonce)``): scripts only from the lab's own
origin or with the response's nonce, no inline event handlers, no plugins, no ``<base>``, no
framing by other sites. Inline ``style`` attributes are allowed (``'unsafe-inline'`` for styles
only): the templates use a few and plotly.js sets styles on the elements it draws.
"""

from __future__ import annotations

import base64
import hashlib
import json
import re
import secrets
from typing import Any

from jinja2 import pass_context
from markupsafe import Markup

_SCRIPT_ESCAPES = {"<": "\\u003c", ">": "\\u003e", "&": "\\u0026", "\u2028": "\\u2028", "\u2029": "\\u2029"}
_SCRIPT_RE = re.compile("[<>&\u2028\u2029]")


def json_for_script(obj: Any) -> str:
    """JSON text safe inside a ``<script>`` element (a string is taken as JSON text already)."""
    text = obj if isinstance(obj, str) else json.dumps(obj, default=str)
    return _SCRIPT_RE.sub(lambda m: _SCRIPT_ESCAPES[m.group(0)], text)


def json_script(obj: Any) -> Markup:
    return Markup(json_for_script(obj))


def json_text(obj: Any, indent: int | None = None) -> str:
    """JSON as a plain string: autoescape makes it safe in text and in quoted attributes."""
    return json.dumps(obj, indent=indent, default=str, ensure_ascii=False)


def new_nonce() -> str:
    return secrets.token_urlsafe(18)


def page_policy(nonce: str) -> str:
    return ("default-src 'self'; "
            f"script-src 'self' 'nonce-{nonce}'; "
            "style-src 'self' 'unsafe-inline'; "
            "img-src 'self' data: blob:; font-src 'self' data:; connect-src 'self'; "
            "frame-src 'self'; worker-src 'self' blob:; "
            "object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'")


def viewer_policy(nonce: str) -> str:
    """The viser client: its one inline bootstrap script (nonce) decompresses the app and adds it
    as a module script, which ``'strict-dynamic'`` trusts; it instantiates WebAssembly. It is
    framed by the lab's own trial page only."""
    return (f"script-src 'nonce-{nonce}' 'strict-dynamic' 'wasm-unsafe-eval'; "
            "style-src 'self' 'unsafe-inline'; img-src 'self' data: blob:; font-src 'self' data:; "
            "connect-src 'self' data: blob:; worker-src 'self' blob:; "
            "object-src 'none'; base-uri 'none'; form-action 'none'; frame-ancestors 'self'")


_INLINE_SCRIPT = re.compile(r"<script(?P<attrs>[^>]*)>(?P<body>.*?)</script>", re.S | re.I)


def inline_script_hashes(html: str) -> list[str]:
    """CSP hash sources of the executable inline scripts of a document (not JSON data blocks)."""
    out = []
    for m in _INLINE_SCRIPT.finditer(html):
        attrs = m.group("attrs")
        if re.search(r"\bsrc\s*=", attrs, re.I) or re.search(r"type\s*=\s*[\"']?application/json", attrs, re.I):
            continue
        digest = hashlib.sha256(m.group("body").encode("utf-8")).digest()
        out.append("'sha256-" + base64.b64encode(digest).decode("ascii") + "'")
    return sorted(set(out))


def report_policy(hashes: list[str]) -> str:
    """A downloaded report opens from a file: nothing but its own inline scripts (by hash) runs,
    nothing is fetched, and its 3D snapshot (an ``iframe srcdoc`` that inherits this policy) may
    start the viser client it carries."""
    return ("default-src 'none'; "
            f"script-src {' '.join(hashes)} 'strict-dynamic' 'wasm-unsafe-eval'; "
            "style-src 'unsafe-inline'; img-src data: blob:; font-src data:; connect-src data: blob:; "
            "worker-src blob:; frame-src 'self' about: data:; object-src 'none'; base-uri 'none'; form-action 'none'")


def add_nonce_to_scripts(html: str, nonce: str) -> str:
    """Give every ``<script`` tag of a (trusted, vendored) document the response's nonce."""
    return re.sub(r"<script(?=[\s>])", f'<script nonce="{nonce}"', html, flags=re.I)


NONCE_KEY = "csp_nonce"


def request_nonce(scope_or_request) -> str:
    """The nonce of this response (the middleware in ``backend.app`` puts one in every HTTP
    request's state and names it in the response's CSP header)."""
    scope = getattr(scope_or_request, "scope", scope_or_request)
    state = scope.setdefault("state", {})
    if NONCE_KEY not in state:
        state[NONCE_KEY] = new_nonce()
    return state[NONCE_KEY]


def _template_nonce(ctx) -> str:
    request = ctx.get("request")
    return request_nonce(request) if request is not None else ""


template_nonce = pass_context(_template_nonce)
