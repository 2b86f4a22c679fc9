"""An interactive viewer: a slider over increments, play/pause, rewind, colour-by, zoom and pan.

It follows a running simulation: on each timer tick the run is refreshed and the slider grows
to the newest increment (the view jumps to it when it was showing the newest). Zoom and pan are
matplotlib's toolbar; the zoomed view is kept while stepping through increments.
"""

from __future__ import annotations

from cdem_post.analysis.quantities import label
from cdem_post.render.figure import COLOR_CHOICES, draw_increment
from cdem_post.run import Run


class Viewer:
    """The viewer's figure and widgets (works under any backend; shown by :meth:`show`)."""

    def __init__(self, run: Run, color: str = "layer", reference="total", follow: bool = True,
                 interval_ms: int = 500):
        import matplotlib.pyplot as plt
        from matplotlib.widgets import Button, RadioButtons, Slider

        self.run = run
        self.color = color
        self.reference = reference
        self.follow = follow
        self.playing = False
        self.fig = plt.figure(figsize=(12, 7))
        self.ax = self.fig.add_axes((0.06, 0.2, 0.68, 0.74))
        self.cax = self.fig.add_axes((0.755, 0.25, 0.015, 0.6))
        n = len(run)
        self.slider = Slider(self.fig.add_axes((0.1, 0.07, 0.5, 0.035)), "increment", 0, max(n - 1, 1),
                             valinit=n - 1, valstep=1)
        self.slider.on_changed(lambda v: self.draw(int(v)))
        self.play_button = Button(self.fig.add_axes((0.63, 0.06, 0.07, 0.05)), "play")
        self.play_button.on_clicked(lambda _e: self.toggle_play())
        self.rewind_button = Button(self.fig.add_axes((0.71, 0.06, 0.07, 0.05)), "rewind")
        self.rewind_button.on_clicked(lambda _e: self.rewind())
        self.radio = RadioButtons(self.fig.add_axes((0.82, 0.3, 0.16, 0.4)), COLOR_CHOICES,
                                  active=COLOR_CHOICES.index(color))
        self.radio.on_clicked(self.set_color)
        self.timer = self.fig.canvas.new_timer(interval=interval_ms)
        self.timer.add_callback(self.tick)
        self.timer.start()
        self.index = None
        self._limits = None
        self.draw(n - 1)

    def draw(self, index: int) -> None:
        keep = self._limits is not None and (self.ax.get_xlim(), self.ax.get_ylim()) != self._limits
        view = (self.ax.get_xlim(), self.ax.get_ylim()) if keep else None
        self.ax.clear()
        self.cax.clear()
        scene = draw_increment(self.ax, self.run, index, self.color, self.reference)
        if scene.colorbar_mappable is not None:
            self.cax.set_visible(True)
            self.fig.colorbar(scene.colorbar_mappable, cax=self.cax, label=label(self.color))
        else:
            self.cax.set_visible(False)
        if view is not None:  # the user zoomed or panned: keep that view
            self.ax.set_xlim(view[0])
            self.ax.set_ylim(view[1])
        self._limits = (self.ax.get_xlim(), self.ax.get_ylim())
        self.index = index
        self.counter = scene.counter
        self.fig.canvas.draw_idle()

    def set_color(self, name: str) -> None:
        self.color = name
        self.draw(self.index)

    def toggle_play(self) -> None:
        self.playing = not self.playing
        self.play_button.label.set_text("pause" if self.playing else "play")
        if self.playing and self.index >= len(self.run) - 1:
            self.slider.set_val(0)

    def rewind(self) -> None:
        self.playing = False
        self.play_button.label.set_text("play")
        self.slider.set_val(0)

    def tick(self) -> None:
        """Timer: follow new increments; advance one frame while playing."""
        at_end = self.index == len(self.run) - 1
        if self.follow and self.run.reader is not None and self.run.refresh():
            self.slider.valmax = len(self.run) - 1
            self.slider.ax.set_xlim(0, max(len(self.run) - 1, 1))
            if at_end and not self.playing:
                self.slider.set_val(len(self.run) - 1)
        if self.playing:
            if self.index < len(self.run) - 1:
                self.slider.set_val(self.index + 1)
            else:
                self.toggle_play()

    def show(self) -> None:
        import matplotlib.pyplot as plt

        plt.show()
