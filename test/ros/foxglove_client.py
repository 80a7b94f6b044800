"""A Foxglove WebSocket client written from the published ws-protocol spec (tests only).

Independent of foxglove-sdk: it speaks the protocol with ``websockets`` (JSON text frames with
an ``op`` field, little-endian binary frames with a one-byte opcode) as documented in
foxglove/ws-protocol docs/spec.md, so the server is checked against the spec rather than
against itself.  A reader thread files every frame; the test thread waits on a condition.
"""

from __future__ import annotations

import json
import struct
import threading
import time
from typing import Any, Callable, Dict, List, Optional, Tuple

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']
OP_MESSAGE_DATA = 0x01
OP_TIME = 0x02
OP_SERVICE_RESPONSE = 0x03
OP_CLIENT_SERVICE_REQUEST = 0x02


class WsClient:
    """One connection; ``received[channel_id]`` = [(log_time_ns, payload bytes), ...]."""

    def __init__(self, url: str, timeout: float = 10.0) -> None:
        self.ws = connect(url, subprotocols=SUBPROTOCOLS, proxy=None, compression=None,
                          max_size=None, open_timeout=timeout, legacy=True)
        self.server_info: Dict[str, Any] = {}
        self.channels: Dict[int, Dict[str, Any]] = {}
        self.services: Dict[str, Dict[str, Any]] = {}
        self.received: Dict[int, List[Tuple[int, bytes]]] = {}
        self.times: List[int] = []
        self.statuses: List[Dict[str, Any]] = []
        self.parameter_values: List[Dict[str, Any]] = []
        self.service_responses: Dict[int, Tuple[int, str, bytes]] = {}
        self.service_failures: Dict[int, Dict[str, Any]] = {}
        self.errors: List[str] = []
        self._sub_to_channel: Dict[int, int] = {}
        self._next_call = 1
        self._cond = threading.Condition()
        self._closed = False
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    # -- reading -------------------------------------------------------------------------------
    def _read(self) -> None:
        while True:
            try:
                frame = self.ws.recv()
            except ConnectionClosed:
                break
            except Exception as exc:  # noqa: BLE001 - reported to the test
                self.errors.append(repr(exc))
                break
            with self._cond:
                if isinstance(frame, str):
                    self._on_text(json.loads(frame))
                else:
                    self._on_binary(frame)
                self._cond.notify_all()
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def _on_text(self, msg: Dict[str, Any]) -> None:
        op = msg.get('op')
        if op == 'serverInfo':
            self.server_info = msg
        elif op == 'advertise':
            for ch in msg['channels']:
                self.channels[ch['id']] = ch
        elif op == 'unadvertise':
            for cid in msg['channelIds']:
                self.channels.pop(cid, None)
        elif op == 'advertiseServices':
            for srv in msg['services']:
                self.services[srv['name']] = srv
        elif op == 'status':
            self.statuses.append(msg)
        elif op == 'parameterValues':
            self.parameter_values.append(msg)
        elif op == 'serviceCallFailure':
            self.service_failures[msg['callId']] = msg

    def _on_binary(self, frame: bytes) -> None:
        op = frame[0]
        if op == OP_MESSAGE_DATA:
            sub_id, stamp = struct.unpack_from('<IQ', frame, 1)
            channel = self._sub_to_channel.get(sub_id)
            if channel is None:
                self.errors.append(f'message for unknown subscription {sub_id}')
                return
            self.received.setdefault(channel, []).append((stamp, bytes(frame[13:])))
        elif op == OP_TIME:
            self.times.append(struct.unpack_from('<Q', frame, 1)[0])
        elif op == OP_SERVICE_RESPONSE:
            service_id, call_id, n = struct.unpack_from('<III', frame, 1)
            encoding = frame[13:13 + n].decode()
            self.service_responses[call_id] = (service_id, encoding, bytes(frame[13 + n:]))
        else:
            self.errors.append(f'unknown binary opcode {op}')

    def wait(self, predicate: Callable[[], bool], timeout: float = 300.0) -> bool:
        end = time.monotonic() + timeout
        with self._cond:
            while not predicate():
                left = end - time.monotonic()
                if left <= 0 or self._closed:
                    return predicate()
                self._cond.wait(left)
            return True

    # -- requests ------------------------------------------------------------------------------
    def send(self, msg: Dict[str, Any]) -> None:
        self.ws.send(json.dumps(msg))

    def subscribe_all(self) -> Dict[str, int]:
        """Subscribe to every advertised channel; topic -> channel id."""
        subs = []
        with self._cond:
            for i, cid in enumerate(sorted(self.channels)):
                self._sub_to_channel[i + 1] = cid
                subs.append({'id': i + 1, 'channelId': cid})
            topics = {ch['topic']: cid for cid, ch in self.channels.items()}
        self.send({'op': 'subscribe', 'subscriptions': subs})
        return topics

    def unsubscribe_all(self) -> None:
        with self._cond:
            ids = list(self._sub_to_channel)
        self.send({'op': 'unsubscribe', 'subscriptionIds': ids})

    def _request(self, msg: Dict[str, Any], request_id: str, timeout: float) -> Dict[str, Any]:
        with self._cond:
            start = len(self.parameter_values)
        self.send(dict(msg, id=request_id))

        def answered() -> Optional[Dict[str, Any]]:
            for m in self.parameter_values[start:]:
                if m.get('id') == request_id:
                    return m
            return None
        assert self.wait(lambda: answered() is not None, timeout), f'no answer to {msg}'
        return answered()

    def get_parameters(self, names: List[str], request_id: str = 'get',
                       timeout: float = 300.0) -> Dict[str, Any]:
        reply = self._request({'op': 'getParameters', 'parameterNames': names}, request_id,
                              timeout)
        return {p['name']: p.get('value') for p in reply['parameters']}

    def set_parameters(self, params: List[Dict[str, Any]], request_id: str = 'set',
                       timeout: float = 300.0) -> Dict[str, Any]:
        reply = self._request({'op': 'setParameters', 'parameters': params}, request_id,
                              timeout)
        return {p['name']: p.get('value') for p in reply['parameters']}

    def call_service(self, name: str, payload: bytes, encoding: str = 'cdr',
                     timeout: float = 300.0) -> bytes:
        service_id = self.services[name]['id']
        with self._cond:
            call_id = self._next_call
            self._next_call += 1
        enc = encoding.encode()
        self.ws.send(struct.pack('<BIII', OP_CLIENT_SERVICE_REQUEST, service_id, call_id,
                                 len(enc)) + enc + payload)
        ok = self.wait(lambda: call_id in self.service_responses
                       or call_id in self.service_failures, timeout)
        assert ok, f'no answer from service {name}'
        if call_id in self.service_failures:
            raise RuntimeError(self.service_failures[call_id]['message'])
        sid, got_encoding, data = self.service_responses[call_id]
        assert sid == service_id and got_encoding == encoding
        return data

    def close(self) -> None:
        try:
            self.ws.close()
        finally:
            self._thread.join(5.0)
