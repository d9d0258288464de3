"""The rating sheet of the paper's figure 6 and the session's other screens, drawn with
Dear ImGui (imgui-bundle) over the presentation window's GL context: a view only, the
session's steps are clapview.experiment.session's."""

import json
import os
from pathlib import Path

from clapview.errors import ClapviewError
from clapview.experiment import sheet

JAPANESE_FONT_PACKAGE = "fonts-ipafont-gothic"


FONT_DIRS = ("/usr/share/fonts", "/usr/local/share/fonts", "~/.local/share/fonts", "~/.fonts")
JAPANESE_FONTS = ("ipag.ttf", "ipagp.ttf", "fonts-japanese-gothic.ttf", "NotoSansCJK-Regular.ttc",
                  "NotoSansCJKjp-Regular.otf", "NotoSansJP-Regular.otf")


def japanese_font():
    """A Japanese font file: the first of JAPANESE_FONTS (IPA Gothic first, as the paper's
    era would have it) under the font folders, or those in $CLAPVIEW_FONT_DIRS."""
    folders = os.environ.get("CLAPVIEW_FONT_DIRS")
    folders = folders.split(os.pathsep) if folders else FONT_DIRS
    found = {}
    for folder in folders:
        for path in Path(folder).expanduser().rglob("*"):
            if path.name in JAPANESE_FONTS and path.is_file():
                found.setdefault(path.name, path)
    for name in JAPANESE_FONTS:
        if name in found:
            return str(found[name])
    raise ClapviewError("no Japanese font found: install one (Debian: apt-get install "
                        f"{JAPANESE_FONT_PACKAGE}), or use --lang en")


class SheetUI:
    """The rating sheet and the other screens, drawn with Dear ImGui."""

    def __init__(self, window, lang):
        from imgui_bundle import imgui
        from imgui_bundle.python_backends.glfw_backend import GlfwRenderer

        self.imgui = imgui
        self.lang = lang
        self.text = sheet.TEXT[lang]
        imgui.create_context()
        io = imgui.get_io()
        io.set_ini_filename("")
        # the sheet reads its keys itself; ImGui's keyboard navigation would let Enter
        # tick whichever point had focus
        io.config_flags &= ~imgui.ConfigFlags_.nav_enable_keyboard.value
        font_file = japanese_font() if lang == "ja" else None
        # ImGui's own font (13 px) drawn larger for English; the Japanese one at 24 px
        self.font = io.fonts.add_font_from_file_ttf(font_file, 24.0) if font_file else None
        self.largest_px = 24.0 if font_file else 20.0
        self.font_px = self.largest_px
        self.eager_frames = 0
        self.renderer = GlfwRenderer(window.handle)
        self.window = window
        self.row = 0
        # Where each point and the Next button are on screen, written to this JSON file
        # when the layout changes: lets tests aim real mouse clicks (X events) at them.
        self.layout_file = os.environ.get("CLAPVIEW_LAYOUT_FILE")
        self._layout, self._written_layout = {}, None

    def _place(self, name):
        if self.layout_file:
            low, high = self.imgui.get_item_rect_min(), self.imgui.get_item_rect_max()
            self._layout[name] = [(low.x + high.x) / 2, (low.y + high.y) / 2]

    def _write_layout(self):
        if self.layout_file and self._layout != self._written_layout:
            Path(self.layout_file).write_text(json.dumps(self._layout))
            self._written_layout = dict(self._layout)

    # an idle screen waits for events this long at most (the goodbye screen's clock, a
    # window closed, still get looked at), and draws a few frames after each event: ImGui
    # spreads a press and its release over two frames
    IDLE_WAIT_S = 0.5
    FRAMES_AFTER_EVENT = 4

    def frame(self, draw, wait=False):
        """One GUI frame over what the GL renderer drew; returns what `draw` returns.
        `wait`: a screen that changes only with input (a sheet, a message) waits for an
        event first instead of being drawn as fast as the machine allows."""
        imgui = self.imgui
        self._layout = {}
        if wait and self.eager_frames == 0:
            if self.window.wait(self.IDLE_WAIT_S):
                self.eager_frames = self.FRAMES_AFTER_EVENT
        else:
            self.window.glfw.poll_events()
            self.eager_frames = max(self.eager_frames - 1, 0)
        self.renderer.process_inputs()
        imgui.new_frame()
        imgui.push_font(self.font, self.font_px)
        result = draw()
        imgui.pop_font()
        imgui.render()
        self.renderer.render(imgui.get_draw_data())
        return result

    def _full_window(self, name, size=None, position=None):
        imgui = self.imgui
        width, height = self.window.framebuffer_size
        imgui.set_next_window_pos(imgui.ImVec2(*(position or (0, 0))))
        imgui.set_next_window_size(imgui.ImVec2(*(size or (width, height))))
        flags = (imgui.WindowFlags_.no_decoration | imgui.WindowFlags_.no_move
                 | imgui.WindowFlags_.no_saved_settings)
        imgui.begin(name, None, flags)

    def message(self, text, button):
        """A screen of text and one button (or Enter); True when pressed. `button` None:
        the text alone (a break counting down: an idle screen is redrawn at least every
        IDLE_WAIT_S, so its seconds move on)."""
        imgui = self.imgui
        self._full_window("message")
        imgui.dummy(imgui.ImVec2(0, 80))
        imgui.text_wrapped(text)
        imgui.dummy(imgui.ImVec2(0, 40))
        pressed = False
        if button is not None:
            pressed = imgui.button(button) or imgui.is_key_pressed(imgui.Key.enter)
            self._place("button")
        imgui.end()
        self._write_layout()
        return pressed

    def record_question(self, field, state):
        """One question of the participant record (a record.Field): its choices, or a
        whole number typed, and "prefer not to say". `state` holds what is chosen
        ("choice") and typed ("text") across frames, and "invalid" once a typed number was
        refused. Returns the answer when Next (or Enter) is pressed, else None."""
        from clapview.experiment.record import DECLINED, DECLINED_TEXT

        imgui = self.imgui
        self._full_window("record")
        imgui.dummy(imgui.ImVec2(0, 40))
        imgui.text_wrapped(self.text["record"])
        imgui.dummy(imgui.ImVec2(0, 20))
        imgui.text(field.question[self.lang])
        options = list(field.choices) if field.kind == "choice" else []
        if field.kind == "number":
            imgui.set_keyboard_focus_here()  # the field takes the keys from the start
            imgui.set_next_item_width(6 * self.font_px)
            changed, text = imgui.input_text(f"##{field.name}", state.get("text", ""),
                                             imgui.InputTextFlags_.chars_decimal.value)
            if imgui.is_item_active():  # placed once it has the keys (a frame later)
                self._place("number")
            else:
                self.eager_frames = self.FRAMES_AFTER_EVENT
            if changed:
                state["text"], state["choice"], state["invalid"] = text[:3], None, False
            if state.get("invalid"):
                imgui.text_colored(imgui.ImVec4(0.8, 0.1, 0.1, 1.0),
                                   self.text["record_invalid"].format(low=field.low,
                                                                      high=field.high))
        for value in options + [DECLINED]:
            shown = DECLINED_TEXT[self.lang] if value == DECLINED else \
                field.shown(value, self.lang)
            if imgui.radio_button(shown, state.get("choice") == value):
                state["choice"] = value
                if value == DECLINED:
                    state["text"], state["invalid"] = "", False
            self._place(f"choice:{value}")
        imgui.dummy(imgui.ImVec2(0, 20))
        answer = state.get("choice") or state.get("text", "").strip() or None
        imgui.begin_disabled(answer is None)
        pressed = imgui.button(self.text["next"]) or imgui.is_key_pressed(imgui.Key.enter)
        self._place("next")
        imgui.end_disabled()
        imgui.end()
        self._write_layout()
        return answer if pressed else None

    def rating_sheet(self, answers, title=None, allow_next=True, size=None, position=None):
        """Draw the 19 rows; returns (item, score) given this frame or "next" or None.

        Mouse: click a point. Keyboard: up/down choose the row, 1-5 or left/right choose
        the point (1 is the left adjective, +2), Enter goes on once every row is answered.
        """
        imgui = self.imgui
        self._full_window("sheet", size, position)
        given = None
        if title:
            imgui.text(title)
        if imgui.is_key_pressed(imgui.Key.down_arrow):
            self.row = min(self.row + 1, len(sheet.ITEMS) - 1)
        if imgui.is_key_pressed(imgui.Key.up_arrow):
            self.row = max(self.row - 1, 0)
        for number_key, score in zip((imgui.Key._1, imgui.Key._2, imgui.Key._3,
                                      imgui.Key._4, imgui.Key._5), sheet.SCORES):
            if imgui.is_key_pressed(number_key):
                given = (self.row + 1, score)
        current = answers.get(self.row + 1)
        for key, step in ((imgui.Key.left_arrow, -1), (imgui.Key.right_arrow, 1)):
            if imgui.is_key_pressed(key):
                position_now = sheet.SCORES.index(current) if current is not None else 2
                moved = min(max(position_now + step, 0), len(sheet.SCORES) - 1)
                given = (self.row + 1, sheet.SCORES[moved])
        if imgui.begin_table("items", 7, imgui.TableFlags_.row_bg):
            imgui.table_setup_column("##left", imgui.TableColumnFlags_.width_stretch)
            for score in sheet.SCORES:
                imgui.table_setup_column(f"{score:+d}" if score else "0",
                                         imgui.TableColumnFlags_.width_fixed)
            imgui.table_setup_column("##right", imgui.TableColumnFlags_.width_stretch)
            imgui.table_headers_row()
            for item in sheet.ITEM_NUMBERS:
                left, right = sheet.labels(item, self.lang)
                imgui.table_next_row()
                if item - 1 == self.row:
                    imgui.table_set_bg_color(imgui.TableBgTarget_.row_bg1,
                                             imgui.get_color_u32(imgui.Col_.header_hovered))
                imgui.table_next_column()
                imgui.align_text_to_frame_padding()  # on the points' line, not above it
                imgui.text(left)
                for score in sheet.SCORES:
                    imgui.table_next_column()
                    if imgui.radio_button(f"##{item}:{score}", answers.get(item) == score):
                        given = (item, score)
                        self.row = item - 1
                    self._place(f"{item}:{score}")
                imgui.table_next_column()
                imgui.align_text_to_frame_padding()
                imgui.text(right)
            imgui.end_table()
        complete = all(item in answers for item in sheet.ITEM_NUMBERS)
        if allow_next:
            if not complete:
                imgui.text_disabled(self.text["unanswered"])
            imgui.begin_disabled(not complete)
            if (imgui.button(self.text["next"]) or imgui.is_key_pressed(imgui.Key.enter)) \
                    and complete and given is None:
                given = "next"
            self._place("next")
            imgui.end_disabled()
        self._fit(imgui.get_cursor_pos_y() + imgui.get_style().window_padding.y,
                  imgui.get_window_height())
        imgui.end()
        self._write_layout()
        return given

    SMALLEST_PX = 11.0  # below this the sheet would be hard to read: it scrolls instead

    def _fit(self, used, available):
        """Text size for the next frame: the largest (up to largest_px) at which the whole
        sheet, row 19 and Next included, fits the window's height. The rows' height grows
        with the text and a padding that does not, so it takes a few frames to settle."""
        if used > available:
            wanted = self.font_px * available / used
        elif used < 0.92 * available and self.font_px < self.largest_px:
            wanted = self.font_px * min(available / used, 1.1)
        else:
            return
        fitted = float(max(self.SMALLEST_PX, min(self.largest_px, int(wanted))))
        if fitted != self.font_px:
            self.font_px = fitted
            self.eager_frames = self.FRAMES_AFTER_EVENT  # settle before waiting again

    def close(self):
        self.renderer.shutdown()
        self.imgui.destroy_context()
