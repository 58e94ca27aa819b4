"""Bokeh controls for the fields of :mod:`gripforce.app.fields`: one :class:`FieldControl` per field.

A float or integer field is a text box (what it runs is what it shows), with a slider beside it where the field
has a scale (:func:`gripforce.app.fields.slider_scale`); a choice is a drop-down, a flag a checkbox. A message
line under the control shows why a value was refused. Values set by the server do not call back.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from bokeh.layouts import column, row
from bokeh.models import Checkbox, CustomJSTickFormatter, Div, Select, Slider, TextInput

from gripforce.app.fields import R20, Field, Section, SliderScale, format_value, parse_text, slider_scale

__all__ = ["FieldControl", "css_name", "section_controls"]

OnValue = Callable[[Field, Any], None]

_ERROR_STYLE = {"color": "#b00020", "font-size": "12px", "white-space": "normal", "overflow-wrap": "anywhere"}


# The slider shows the value its handle stands for as it moves, computed in the page (no message per step)
_LOG_JS = """
const e = Math.floor(tick / 20);
return String(Number(R20[tick - 20 * e] + "e" + (exp0 + e)));
"""
_LINEAR_JS = "return String(Number((lo + (hi - lo) * tick / steps).toPrecision(12)));"


def _formatter(scale: SliderScale) -> CustomJSTickFormatter:
    """The slider's label: what :meth:`SliderScale.value` gives, written in the page."""
    if scale.kind == "log":
        return CustomJSTickFormatter(args={"R20": list(R20), "exp0": scale.exp0}, code=_LOG_JS)
    return CustomJSTickFormatter(args={"lo": scale.lo, "hi": scale.hi, "steps": scale.steps}, code=_LINEAR_JS)


def css_name(path: str) -> str:
    """A CSS class for the control of ``path`` (``gf-field-workpiece-k_w``), for tests and styling."""
    return "gf-field-" + "".join(c if c.isalnum() or c in "_-" else "-" for c in path)


class FieldControl:
    """The control of one field; ``on_value(field, value)`` is called with what the user entered.

    ``value`` is the parsed text (possibly still text, when it is no number), the slider's value, the checkbox's
    state or the chosen option: the caller checks it and calls :meth:`accepted` or :meth:`refused`.
    """

    def __init__(self, fld: Field, value: Any, on_value: OnValue, width: int = 380) -> None:
        self.field = fld
        self._on_value = on_value
        self._quiet = False
        self.scale: SliderScale | None = None
        self._format_of: SliderScale | None = None  # the scale the slider's label formatter was made for
        self.slider: Slider | None = None
        self.text: TextInput | None = None
        self.select: Select | None = None
        self.check: Checkbox | None = None
        tip = fld.doc + (f"; valid: {fld.domain}" if fld.domain else "")
        self.message = Div(text="", visible=False, styles=_ERROR_STYLE, width=width - 10,
                           css_classes=["gf-message"])
        self._shown_message: str | None = None  # what the message line shows (reading the model costs more)
        cls = [css_name(fld.path)]
        if fld.kind == "choice":
            self.select = Select(title=fld.label, value=str(value), options=list(fld.choices), width=width - 20,
                                 description=tip or None)
            self.select.on_change("value", self._choice)
            main: Any = self.select
        elif fld.kind == "bool":
            self.check = Checkbox(label=f"{fld.name}: {fld.doc}", active=bool(value), width=width - 20)
            self.check.on_change("active", self._flag)
            main = self.check
        else:
            self.text = TextInput(title=fld.label, value=format_value(value), width=130, description=tip or None,
                                  css_classes=["gf-text"])
            self.text.on_change("value", self._typed)
            self.slider = Slider(start=0, end=1, value=0, step=1, title="", width=width - 160, visible=False,
                                 css_classes=["gf-slider"], margin=(5, 5, 5, 10))
            self.slider.on_change("value_throttled", self._released)
            self._set_scale(value)
            main = row(self.text, self.slider)
        self.layout = column(main, self.message, css_classes=cls, margin=(0, 0, 4, 0))

    # ------------------------------------------------------------------------------------------ from the user
    def _typed(self, attr: str, old: str, new: str) -> None:
        if not self._quiet:
            self._on_value(self.field, parse_text(self.field, new))

    def _released(self, attr: str, old: Any, new: int) -> None:
        if not self._quiet and self.scale is not None and new is not None:
            self._on_value(self.field, self.scale.value(int(new)))

    def _choice(self, attr: str, old: str, new: str) -> None:
        if not self._quiet:
            self._on_value(self.field, new)

    def _flag(self, attr: str, old: bool, new: bool) -> None:
        if not self._quiet:
            self._on_value(self.field, bool(new))

    # --------------------------------------------------------------------------------------- from the server
    def _quietly(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
        self._quiet = True
        try:
            fn(*args, **kwargs)
        finally:
            self._quiet = False

    def _set_scale(self, value: Any) -> None:
        """Place the slider at ``value``, re-centring a logarithmic one that ``value`` falls outside of."""
        if self.slider is None:
            return
        pos = self.scale.position(value) if self.scale is not None and isinstance(value, float) else None
        if pos is None:
            self.scale = slider_scale(self.field, value)
            pos = self.scale.position(value) if self.scale is not None else None
        if self.scale is None or pos is None:
            self.slider.visible = False
            return
        changes: dict[str, Any] = {"start": self.scale.start, "end": self.scale.end, "value": pos, "visible": True}
        if self._format_of is not self.scale:
            changes["format"] = _formatter(self.scale)
            self._format_of = self.scale
        self._quietly(self.slider.update, **changes)

    def show(self, value: Any) -> None:
        """Show ``value`` (the setting's) without calling back, and clear any message."""
        self.refused(None)
        if self.text is not None:
            if parse_text(self.field, self.text.value) != value:
                self._quietly(setattr, self.text, "value", format_value(value))
            self._set_scale(value)
        elif self.select is not None and self.select.value != value:
            self._quietly(setattr, self.select, "value", str(value))
        elif self.check is not None and self.check.active != value:
            self._quietly(setattr, self.check, "active", bool(value))

    def accepted(self, value: Any) -> None:
        """The entered value was taken: show it as the setting holds it."""
        self.show(value)

    def refused(self, message: str | None) -> None:
        """Show why the entered value was refused (None: clear)."""
        message = message or None
        if message != self._shown_message:  # an unchanged line sends nothing
            self._shown_message = message
            self.message.update(text=message or "", visible=bool(message))


def section_controls(sec: Section, values: dict[str, Any], on_value: OnValue, width: int = 380
                     ) -> list[FieldControl]:
    """The controls of a section's fields, in the dataclass's order."""
    return [FieldControl(f, values[f.path], on_value, width) for f in sec.fields]
