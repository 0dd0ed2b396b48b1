"""The Gradio page of ``motioncraft serve``: inputs on the left, the 3D view, the video and downloads on the right.

The Generate tab's event, ``generate`` (also the page's HTTP API, ``/generate``), runs a
:class:`~motioncraft.app.session.Request` through :class:`~motioncraft.app.session.Studio`. With a loaded branch
whose plugin can stream (speech), the Live tab streams the microphone in 1 s chunks (``/live``) through a
:class:`~motioncraft.app.live.LiveSession` per browser session. Gradio's queue is the worker: one event at a
time on the shared model (one ``concurrency_id``, limit 1), at most ``max_queue`` waiting, a generation with a
progress bar over the sampling steps. A user error is shown as one short line in the
status box; an internal error as its type only (the traceback goes to the server's log, never to the page).

Offline by construction: Gradio serves its own scripts and fonts (the theme uses locally served fonts only),
the 3D viewer's script is inlined in the page head, and telemetry is switched off before Gradio is imported.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any

from motioncraft.app.session import Request, Studio
from motioncraft.errors import MotionCraftError

__all__ = ["build_page", "launch", "page_head"]

LOG = logging.getLogger("motioncraft.serve")
#: the one worker every model-using event queues on (generation and live chunks share the loaded model)
WORKER = "model"
_CSS = """
#mc-status p { margin: 0; }
#mc-status .mc-error { color: #b42318; font-weight: 600; }
footer { display: none !important; }
"""


def _gradio():
    os.environ.setdefault("GRADIO_ANALYTICS_ENABLED", "False")
    try:
        import gradio as gr
    except ImportError:
        raise MotionCraftError("motioncraft serve needs the app extra: pip install 'motioncraft[app]'") from None
    return gr


def page_head() -> str:
    """The ``<head>`` additions: the 3D viewer's script, inlined (no file to fetch, no CDN)."""
    from motioncraft.viewer import viewer_script

    return f"<script>{viewer_script()}</script>"


def build_page(
    studio: Studio,
    *,
    max_queue: int = 16,
    default_steps: int = 50,
    live_steps: int | None = None,
    title: str = "MotionCraft",
) -> Any:
    """The page as a queued ``gr.Blocks`` (launch it with :func:`launch`); ``live_steps``: the Live tab's default
    steps per window (None: a stream's default, :func:`~motioncraft.generation.streaming.stream_steps`)."""
    gr = _gradio()
    modalities = studio.modalities
    with gr.Blocks(title=title, analytics_enabled=False) as page:
        gr.Markdown(
            f"## {title}\nWhole-body SMPL-X motion from text"
            + "".join(f", {m}" for m in modalities)
            + ". Drag the 3D view to turn it around."
        )
        live_modality = studio.live_modality
        with gr.Tab("Generate", elem_id="mc-tab-generate"), gr.Row():
            with gr.Column(scale=1):
                text = gr.Textbox(label="Prompt", placeholder="a person walks forward and waves", elem_id="mc-prompt")
                with gr.Accordion("Prompt timeline", open=False):
                    timeline = gr.Textbox(
                        label="One 'SECONDS caption' a line (replaces the prompt)",
                        lines=4,
                        placeholder="0 a person walks forward\n4 then sits down",
                        elem_id="mc-timeline",
                    )
                inputs = []
                for name in modalities:
                    if studio.is_audio(name):
                        inputs.append(
                            gr.Audio(
                                label=f"{name} (upload or record)",
                                sources=["upload", "microphone"],
                                type="filepath",
                                format=None,
                                elem_id=f"mc-input-{name}",
                            )
                        )
                    else:
                        inputs.append(gr.File(label=f"{name} input", type="filepath", elem_id=f"mc-input-{name}"))
                if studio.unloaded_modalities:
                    gr.Markdown(
                        f"Also installed: {', '.join(studio.unloaded_modalities)}. Their inputs appear when the "
                        "server is started with a branch trained for them (`motioncraft serve --branch ...`).",
                        elem_id="mc-unloaded",
                    )
                with gr.Accordion("Settings", open=True):
                    seconds = gr.Number(
                        label=f"Seconds (blank: the audio's length, or 6; at most {studio.max_seconds:g})",
                        value=4.0,
                        minimum=0,
                        maximum=studio.max_seconds,
                        elem_id="mc-seconds",
                    )
                    seed, steps = _seed_and_steps(gr, studio, default_steps, "Sampling steps", "mc")
                    # text boxes, not numbers: blank must mean "the model's default" (a number box sends 0)
                    guidance = [
                        gr.Textbox(
                            label="Text guidance", placeholder="blank: the model's schedule", elem_id="mc-guidance-text"
                        )
                    ]
                    scales = []
                    for name in modalities:
                        guidance.append(
                            gr.Textbox(
                                label=f"{name} guidance",
                                placeholder="blank: the plugin's default",
                                elem_id=f"mc-guidance-{name}",
                            )
                        )
                        scales.append(
                            gr.Slider(
                                0.0, 2.0, value=1.0, step=0.05, label=f"{name} branch scale", elem_id=f"mc-scale-{name}"
                            )
                        )
                    style = gr.Radio(
                        ["skeleton", "mannequin"], value="skeleton", label="Video style", elem_id="mc-style"
                    )
                button = gr.Button("Generate", variant="primary", elem_id="mc-generate")
            with gr.Column(scale=2):
                status = gr.Markdown("Type a prompt (or add audio) and press Generate.", elem_id="mc-status")
                view = gr.HTML(label="3D view", elem_id="mc-view")
                video = gr.Video(label="Video", elem_id="mc-video", interactive=False)
                files = gr.File(
                    label="Downloads: npz (AMASS), BVH, glTF (mannequin), motion.json",
                    file_count="multiple",
                    interactive=False,
                    elem_id="mc-downloads",
                )
        if live_modality is not None:
            if live_steps is None:
                from motioncraft.generation.streaming import stream_steps

                live_steps = stream_steps(studio.pipeline)
            _live_tab(gr, studio, live_modality, live_steps)

        names = [
            "text",
            "timeline",
            *(f"input:{m}" for m in modalities),
            "seconds",
            "seed",
            "steps",
            "guidance:text",
            *(f"guidance:{m}" for m in modalities),
            *(f"scale:{m}" for m in modalities),
            "style",
        ]

        def generate(*values: Any, progress: Any = gr.Progress()) -> tuple[Any, Any, Any, str]:  # noqa: B008 (Gradio's idiom)
            fields = dict(zip(names, values, strict=True))
            try:
                request = _request(fields, modalities)

                def step(done: int, total: int) -> None:
                    progress((done, total), desc="sampling", unit="steps")

                result = studio.generate(request, progress=step)
            except MotionCraftError as exc:
                return gr.update(), gr.update(), gr.update(), _error(_short(exc))
            except Exception as exc:  # a bug: the log gets the traceback, the page one line
                LOG.exception("generation failed")
                return (
                    gr.update(),
                    gr.update(),
                    gr.update(),
                    _error(f"internal error ({type(exc).__name__}); see the server log"),
                )
            motion = result.motion
            note = (
                f"Generated {motion.seconds:.2f} s ({motion.num_frames} frames at {motion.fps:g} fps), "
                f"seed {request.seed}, {request.steps} steps."
            )
            return result.viewer, str(result.video), [str(p) for p in result.downloads.values()], note

        button.click(
            generate,
            [text, timeline, *inputs, seconds, seed, steps, *guidance, *scales, style],
            [view, video, files, status],
            api_name="generate",
            concurrency_limit=1,
            concurrency_id=WORKER,
        )
    page.queue(max_size=max_queue, default_concurrency_limit=1)
    return page


def _seed_and_steps(gr: Any, studio: Studio, default_steps: int, label: str, prefix: str) -> tuple[Any, Any]:
    """A row of the seed box and the steps slider (``#{prefix}-seed``, ``#{prefix}-steps``)."""
    with gr.Row():
        seed = gr.Number(label="Seed", value=0, precision=0, elem_id=f"{prefix}-seed")
        steps = gr.Slider(
            1,
            studio.max_steps,
            value=min(default_steps, studio.max_steps),
            step=1,
            label=label,
            elem_id=f"{prefix}-steps",
        )
    return seed, steps


def _live_tab(gr: Any, studio: Studio, modality: str, default_steps: int) -> None:
    """The Live tab: the microphone streams 1 s chunks; each chunk's motion replaces the 3D view, which plays
    from the newest second (``api_name="live"``; ``/live_end`` when recording stops)."""
    with gr.Tab("Live (microphone)", elem_id="mc-tab-live"):
        gr.Markdown(
            f"Talk into the microphone: the {modality} branch moves the body as you speak, one second at a time "
            "(the view plays the newest second; its motion is out about a second after its audio).",
        )
        with gr.Row():
            with gr.Column(scale=1):
                mic = gr.Audio(
                    label="Microphone", sources=["microphone"], type="numpy", streaming=True, elem_id="mc-live-mic"
                )
                text = gr.Textbox(label="Prompt held for the stream (optional)", elem_id="mc-live-prompt")
                seed, steps = _seed_and_steps(gr, studio, default_steps, "Sampling steps per window", "mc-live")
            with gr.Column(scale=2):
                status = gr.Markdown("Press record to start.", elem_id="mc-live-status")
                view = gr.HTML(label="3D view", elem_id="mc-live-view")
        # one LiveSession per browser session, dropped 10 minutes after its last chunk
        session = gr.State(None, time_to_live=600)

    def fail(exc: Exception) -> tuple[Any, str, None]:
        if isinstance(exc, MotionCraftError):
            return gr.update(), _error(_short(exc)), None
        LOG.exception("live generation failed")
        return gr.update(), _error(f"internal error ({type(exc).__name__}); see the server log"), None

    def push(chunk: Any, prompt: str, seed_value: Any, steps_value: Any, live: Any) -> tuple[Any, str, Any]:
        if chunk is None:
            return gr.update(), "Press record to start.", live
        rate, samples = chunk
        try:
            if live is None:
                live = studio.open_live(int(rate), text=prompt, seed=int(seed_value or 0), steps=int(steps_value))
            update = live.push(samples, sample_rate=int(rate))
        except Exception as exc:  # noqa: BLE001 (one line on the page either way)
            return fail(exc)
        return (update.viewer if update.viewer is not None else gr.update()), update.status(), live

    def end(live: Any) -> tuple[Any, str, None]:
        if live is None:
            return gr.update(), "Press record to start.", None
        try:
            update = live.finish()
        except Exception as exc:  # noqa: BLE001
            return fail(exc)
        viewer = update.viewer if update.viewer is not None else gr.update()
        return viewer, f"Stopped. {update.status()}", None

    mic.stream(
        push,
        [mic, text, seed, steps, session],
        [view, status, session],
        api_name="live",
        stream_every=1.0,
        time_limit=None,
        concurrency_limit=1,
        concurrency_id=WORKER,
        show_progress="hidden",
    )
    mic.stop_recording(end, [session], [view, status, session], api_name="live_end", concurrency_id=WORKER)


def launch(page: Any, studio: Studio, *, host: str = "127.0.0.1", port: int | None = None, block: bool = True) -> Any:
    """Serve ``page`` on ``host:port`` (no share link, no telemetry); returns Gradio's app when not blocking."""
    gr = _gradio()
    theme = gr.themes.Default(
        font=[gr.themes.LocalFont("IBM Plex Sans"), "ui-sans-serif", "sans-serif"],
        font_mono=[gr.themes.LocalFont("IBM Plex Mono"), "ui-monospace", "monospace"],
    )
    app, _, _ = page.launch(
        server_name=host,
        server_port=port,
        share=False,
        inbrowser=False,
        prevent_thread_lock=not block,
        allowed_paths=[str(studio.root)],
        quiet=False,
        theme=theme,
        css=_CSS,
        head=page_head(),
        footer_links=[],
        mcp_server=False,
        ssr_mode=False,
        pwa=False,
    )
    return app


def _request(fields: dict[str, Any], modalities: list[str]) -> Request:
    def number(value: Any, what: str) -> float | None:
        if value is None or value == "":
            return None
        try:
            return float(value)
        except (TypeError, ValueError):
            raise MotionCraftError(f"{what} must be a number, got {value!r}") from None

    guidance = {name: number(fields[f"guidance:{name}"], f"{name} guidance") for name in ["text", *modalities]}
    seconds = number(fields["seconds"], "seconds")
    return Request(
        text=fields["text"] or None,
        timeline=fields["timeline"] or None,
        inputs={m: fields[f"input:{m}"] for m in modalities if fields[f"input:{m}"]},
        seconds=seconds or None,
        seed=int(number(fields["seed"], "seed") or 0),
        steps=int(number(fields["steps"], "steps") or 1),
        guidance={k: v for k, v in guidance.items() if v is not None},
        scales={m: float(fields[f"scale:{m}"]) for m in modalities},
        style=str(fields["style"] or "skeleton"),
    )


def _short(exc: MotionCraftError) -> str:
    """The error's one line, naming an uploaded file by its name only (never the server's folders)."""
    reason = " ".join(str(exc.reason).split())
    return f"{Path(exc.path).name}: {reason}" if exc.path is not None else reason


def _error(message: str) -> str:
    import html

    return f'<span class="mc-error">Error: {html.escape(message)}</span>'
