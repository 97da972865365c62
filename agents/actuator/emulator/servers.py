"""Transports of an emulated board: a pty whose path pyserial opens, and a TCP port
(``socket://127.0.0.1:PORT``)."""

from __future__ import annotations

import os
import socket
import threading
import tty

from agents.actuator.emulator.board import Board

__all__ = ["PtyServer", "TcpServer"]


class PtyServer:
    """Serves a board on a pseudo-terminal; ``path`` is what the host opens."""

    def __init__(self, board: Board):
        self.board = board
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        tty.setraw(self._master)
        self.path = os.ttyname(self._slave)
        self._closed = False
        board.write = self._write
        self._thread = threading.Thread(target=self._read_loop, name="pty-server", daemon=True)
        self._thread.start()

    def _write(self, data: bytes) -> None:
        if not self._closed:
            os.write(self._master, data)

    def _read_loop(self) -> None:
        import select

        while not self._closed:
            try:
                r, _, _ = select.select([self._master], [], [], 0.2)
                if not r:
                    continue
                data = os.read(self._master, 4096)
            except OSError:
                return
            if data:
                self.board.receive(data)

    def close(self) -> None:
        """Close the pty (to the host this looks like the cable being pulled)."""
        if self._closed:
            return
        self._closed = True
        self._thread.join(timeout=2)
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass


class TcpServer:
    """Serves a board on a TCP port (``socket://HOST:PORT`` for pyserial), one client at a
    time. With ``reset_on_connect`` each new connection resets the board, like opening the
    USB serial port of a real Arduino does."""

    def __init__(self, board: Board, host: str = "127.0.0.1", port: int = 0, reset_on_connect=True):
        self.board = board
        self.reset_on_connect = reset_on_connect
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind((host, port))
        self._sock.listen(1)
        self._sock.settimeout(0.2)
        self.host, self.port = self._sock.getsockname()[:2]
        self.url = f"socket://{self.host}:{self.port}"
        self._client: socket.socket | None = None
        self._lock = threading.Lock()
        self._closed = False
        self.accepting = True
        self.connections = 0
        board.write = self._write
        self._thread = threading.Thread(target=self._serve, name="tcp-server", daemon=True)
        self._thread.start()

    def _write(self, data: bytes) -> None:
        with self._lock:
            c = self._client
        if c is not None:
            try:
                c.sendall(data)
            except OSError:
                pass

    def _serve(self) -> None:
        while not self._closed:
            try:
                conn, _ = self._sock.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            if not self.accepting:
                conn.close()
                continue
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            conn.settimeout(0.2)
            with self._lock:
                self._client = conn
            if self.reset_on_connect:
                self.board.reset()
            self.connections += 1  # counted after the reset: bytes sent from now on arrive
            while not self._closed:
                try:
                    data = conn.recv(4096)
                except TimeoutError:
                    with self._lock:
                        if self._client is not conn:
                            break
                    continue
                except OSError:
                    break
                if not data:
                    break
                self.board.receive(data)
            with self._lock:
                if self._client is conn:
                    self._client = None
            try:
                conn.close()
            except OSError:
                pass

    def unplug(self) -> None:
        """Drop the current client (the host sees the cable pulled)."""
        with self._lock:
            c, self._client = self._client, None
        if c is not None:
            try:
                c.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            c.close()

    def close(self) -> None:
        self._closed = True
        self.unplug()
        try:
            self._sock.close()
        except OSError:
            pass
        self._thread.join(timeout=2)
