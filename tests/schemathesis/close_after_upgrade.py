"""Loaded by schemathesis (SCHEMATHESIS_HOOKS) in tests/tests/schemathesis.rs.

After a 101 Switching Protocols the connection belongs to the new protocol (RFC 9110
section 15.2.2; here the WebSocket of GET /api/live): a client must not send HTTP on it
again. requests does not know that and puts the connection back into its pool, so the next
request of the run would be written into the WebSocket and read its frames as an answer.
This closes such a connection as a WebSocket-aware client would; nothing else changes.
"""

import requests.adapters

_build_response = requests.adapters.HTTPAdapter.build_response


def _build_response_closing_upgraded(self, req, resp):
    response = _build_response(self, req, resp)
    if resp.status == 101:
        connection = getattr(resp, "connection", None)
        if connection is not None:
            connection.close()
    return response


requests.adapters.HTTPAdapter.build_response = _build_response_closing_upgraded
