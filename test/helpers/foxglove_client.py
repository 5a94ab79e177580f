"""A minimal Foxglove WebSocket client for the tests (``websockets``, the
foxglove.sdk.v1 / foxglove.websocket.v1 subprotocols): channels, subscriptions, replies."""
import json
import struct
import time
from collections import defaultdict

from websockets.sync.client import connect

__all__ = ['Client', 'SUBPROTOCOLS', 'connect_to']

SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']


class Client:
    """A minimal foxglove.websocket.v1 client: channels, subscriptions, JSON replies."""

    def __init__(self, ws):
        self.ws = ws
        self.channels = {}                   # topic -> advertised channel
        self.data = defaultdict(list)        # subscription id -> [(log time ns, payload)]
        self.replies = []

    def pump(self, seconds):
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            try:
                frame = self.ws.recv(timeout=left)
            except TimeoutError:
                return
            if isinstance(frame, bytes):
                if frame[0] == 1:            # message data: sub id u32, log time u64, payload
                    sub, log_time = struct.unpack_from('<IQ', frame, 1)
                    self.data[sub].append((log_time, frame[13:]))
                continue
            msg = json.loads(frame)
            if msg['op'] == 'advertise':
                self.channels.update({c['topic']: c for c in msg['channels']})
            else:
                self.replies.append(msg)

    def wait_for(self, predicate, timeout_s=30.0):
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            found = predicate()
            if found:
                return found
            self.pump(0.1)
        raise AssertionError('timed out; replies: ' + repr(self.replies[-5:]))

    def subscribe(self, topics, timeout_s=30.0):
        """Subscribe to `topics` once advertised; returns their subscription ids."""
        self.wait_for(lambda: all(t in self.channels for t in topics), timeout_s)
        ids = {t: len(self.data) + 100 + i for i, t in enumerate(topics)}
        self.send(op='subscribe', subscriptions=[
            {'id': ids[t], 'channelId': self.channels[t]['id']} for t in topics])
        return ids

    def send(self, **msg):
        self.ws.send(json.dumps(msg))

    def reply(self, op, request_id, timeout_s=30.0):
        return self.wait_for(lambda: next((r for r in self.replies if r['op'] == op
                                           and r.get('id') == request_id), None), timeout_s)


def connect_to(port, timeout_s=60.0):
    """A connection to the server on `port`, which may still be starting."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return connect(f'ws://127.0.0.1:{port}', subprotocols=SUBPROTOCOLS, max_size=None,
                           open_timeout=5)
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)
