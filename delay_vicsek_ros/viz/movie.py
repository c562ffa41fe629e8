"""Movie files from RGB frames: MP4 (H.264), WebM (VP9) and GIF, encoded with PyAV.

PyAV's wheel ships the FFmpeg libraries (libx264, libvpx, the GIF encoder), so nothing outside the
Python environment is needed. A movie is written to a temporary name beside its target and renamed
only when it is complete: a failed or interrupted render leaves no partial file.
"""
from __future__ import annotations

import os
import tempfile
from fractions import Fraction
from typing import NamedTuple

import numpy as np

from ..errors import UserError

__all__ = ["MovieError", "MovieWriter", "FORMATS", "movie_format", "check_writable",
           "read_movie"]


class MovieError(UserError):
    """A movie cannot be written (unknown format, unwritable path, bad frame size)."""


class _Format(NamedTuple):
    container: str
    codec: str
    pix_fmt: str
    options: dict


#: file suffix -> (container, codec, pixel format, codec options)
FORMATS: dict[str, _Format] = {
    ".mp4": _Format("mp4", "libx264", "yuv420p", {"preset": "veryfast", "crf": "26"}),
    ".webm": _Format("webm", "libvpx-vp9", "yuv420p",
                     {"deadline": "realtime", "cpu-used": "8", "crf": "32", "b": "0"}),
    ".gif": _Format("gif", "gif", "pal8", {}),
}


def movie_format(path: str | os.PathLike) -> str:
    """The suffix of ``path`` if it is a supported movie format, else MovieError."""
    suffix = os.path.splitext(os.fspath(path))[1].lower()
    if suffix not in FORMATS:
        raise MovieError(f"output {os.fspath(path)!r} has an unknown movie format "
                         f"{suffix or '(no suffix)'!r}: expected one of {', '.join(FORMATS)}")
    return suffix


def check_writable(path: str | os.PathLike) -> str:
    """MovieError unless a movie can be created at ``path`` (a known suffix, not a directory, in
    an existing writable directory); returns the directory."""
    path = os.path.abspath(os.fspath(path))
    movie_format(path)
    directory = os.path.dirname(path)
    if os.path.isdir(path):
        raise MovieError(f"output {path!r} is a directory")
    if not os.path.isdir(directory):
        raise MovieError(f"cannot write {path!r}: directory {directory!r} does not exist")
    if not os.access(directory, os.W_OK | os.X_OK):
        raise MovieError(f"cannot write {path!r}: directory {directory!r} is not writable")
    return directory


class MovieWriter:
    """Write equally sized RGB frames (H, W, 3) uint8 at ``fps`` frames per second.

    ``path`` must end in .mp4, .webm or .gif and its directory must exist and be writable
    (checked here, before any frame is rendered). Width and height must be even for MP4/WebM
    (4:2:0 chroma). Use as a context manager: on an exception the temporary file is removed and
    ``path`` is left untouched; :meth:`close` renames the finished movie to ``path``.
    """

    def __init__(self, path: str | os.PathLike, width: int, height: int, fps: float):
        self.path = os.path.abspath(os.fspath(path))
        self.suffix = movie_format(self.path)
        if not (isinstance(fps, (int, float)) and 0.1 <= fps <= 240):
            raise MovieError(f"fps = {fps!r} is out of range: valid range [0.1, 240]")
        spec = FORMATS[self.suffix]
        if width < 16 or height < 16 or (spec.pix_fmt == "yuv420p" and (width % 2 or height % 2)):
            raise MovieError(f"frame size {width}x{height} px is not valid for {self.suffix}: "
                             "both at least 16 px" + (" and even" if spec.pix_fmt == "yuv420p"
                                                      else ""))
        directory = check_writable(self.path)
        try:
            fd, self._tmp = tempfile.mkstemp(prefix=".", suffix=".part" + self.suffix,
                                             dir=directory)
            os.close(fd)
        except OSError as exc:
            raise MovieError(f"cannot write {self.path!r}: {exc.strerror or exc}") from None
        import av

        self.width, self.height = int(width), int(height)
        self.frames = 0
        self._palette = None
        try:
            self._container = av.open(self._tmp, mode="w", format=spec.container)
            rate = Fraction(fps).limit_denominator(1001)
            self._stream = self._container.add_stream(spec.codec, rate=rate,
                                                      options=dict(spec.options))
            self._stream.width, self._stream.height = self.width, self.height
            self._stream.pix_fmt = spec.pix_fmt
        except Exception:
            self._discard()
            raise
        import queue
        import threading

        self._queue: queue.Queue = queue.Queue(maxsize=8)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._encode_loop, name="movie-encoder",
                                        daemon=True)
        self._thread.start()

    def write(self, rgb: np.ndarray) -> None:
        """Append one frame, (H, W, 3) uint8 RGB (an RGBA buffer's first three channels will
        do)."""
        import av

        if rgb.shape[:2] != (self.height, self.width) or rgb.shape[2] < 3:
            raise MovieError(f"frame {self.frames} has shape {rgb.shape}, expected "
                             f"({self.height}, {self.width}, 3)")
        if self.suffix == ".gif":
            frame = av.VideoFrame.from_ndarray(self._quantize(rgb[..., :3]), format="pal8")
        else:
            if rgb.shape[2] == 4 and rgb.flags.c_contiguous:  # the canvas buffer as it is
                frame = av.VideoFrame.from_ndarray(rgb, format="rgba")
            else:
                frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb[..., :3]),
                                                   format="rgb24")
        frame.pts = self.frames
        self._raise_encoder_error()
        self._queue.put(frame)
        self.frames += 1

    # The encoder runs in a thread of its own: PyAV releases the GIL while FFmpeg encodes, so
    # drawing the next frame (matplotlib, in this thread) and encoding this one overlap.
    def _encode_loop(self) -> None:
        try:
            while True:
                frame = self._queue.get()
                if frame is None:
                    break
                for packet in self._stream.encode(frame):
                    self._container.mux(packet)
        except BaseException as exc:  # noqa: BLE001 - re-raised in the writing thread
            self._error = exc
            while self._queue.get() is not None:  # unblock the writer until it stops
                pass

    def _raise_encoder_error(self) -> None:
        if self._error is not None:
            raise MovieError(f"encoding {self.path!r} failed: {self._error}") from self._error

    def _stop_encoder(self) -> None:
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()

    def _quantize(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """GIF: one 256-colour palette (from the first frame) for the whole movie, so colours
        do not flicker from frame to frame."""
        from PIL import Image

        img = Image.fromarray(np.ascontiguousarray(rgb), "RGB")
        if self._palette is None:
            self._palette = img.quantize(colors=256, method=Image.Quantize.MEDIANCUT)
            pal = np.zeros((256, 4), np.uint8)
            colors = np.frombuffer(bytes(self._palette.getpalette()[:768]), np.uint8)
            colors = colors.reshape(-1, 3)
            pal[:len(colors), 1:] = colors
            pal[:, 0] = 255
            self._argb = pal
        idx = img.quantize(palette=self._palette, dither=Image.Dither.NONE)
        return np.asarray(idx, np.uint8), self._argb

    def close(self) -> str:
        """Flush the encoder, close the file and rename it to ``path``; returns ``path``."""
        try:
            self._stop_encoder()
            self._raise_encoder_error()
            for packet in self._stream.encode(None):
                self._container.mux(packet)
            self._container.close()
        except Exception:
            self._discard()
            raise
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(self._tmp, 0o666 & ~umask)  # mkstemp made it private
        os.replace(self._tmp, self.path)
        return self.path

    def _discard(self) -> None:
        thread = getattr(self, "_thread", None)
        if thread is not None and thread.is_alive():
            self._queue.put(None)
            thread.join()
        try:
            container = getattr(self, "_container", None)
            if container is not None:
                container.close()
        except Exception:  # noqa: BLE001 - the file is removed anyway
            pass
        try:
            os.unlink(self._tmp)
        except OSError:
            pass

    def __enter__(self) -> "MovieWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self._discard()


def read_movie(path: str | os.PathLike, max_frames: int | None = None
               ) -> tuple[np.ndarray, float]:
    """Decode a movie into (frames (T, H, W, 3) uint8 RGB, frames per second); at most
    ``max_frames`` frames if given."""
    import av

    frames = []
    with av.open(os.fspath(path)) as container:
        stream = container.streams.video[0]
        fps = float(stream.average_rate or stream.guessed_rate or 0)
        for f in container.decode(stream):
            frames.append(f.to_ndarray(format="rgb24"))
            if max_frames is not None and len(frames) >= max_frames:
                break
    if not frames:
        return np.zeros((0, 0, 0, 3), np.uint8), fps
    return np.stack(frames), fps
