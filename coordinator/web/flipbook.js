// The one-job page's flipbook: the job's finished frames in frame order as
// a strip of thumbnails and a player. The player is scrubbed with the
// keyboard (←/→ a frame, Space play/pause, Home/End the first/last) and the
// mouse (drag across the picture, or the slider), shows each frame's time
// of day (17:30), and plays at the animation's frame rate.
//
// Frame rate: the API gives none (a scene's animation has a time step in
// hours, not a rate), so the player uses 30 frames a second, the seed's
// rate (its timeIncrement is 0.1/30 h) and the client's default for
// `dusk submit --video` (client/src/dusk/video.py, DEFAULT_FPS). A job of
// every Nth frame (`--frames 0-509x10`) is played in animation time: each
// finished frame stays up for its gap to the next one (N/30 s), at most a
// quarter of a second, so a preview lasts as long as the shot.

import { h, replace, timeOfDay } from "./ui.js";

export const FPS = 30;
const MAX_HOLD = 0.25;
const STRIP = 96;

function thumb(frame, size) {
  const url = new URL(frame.thumbnail_url || "", location.origin);
  url.searchParams.set("size", String(size));
  return url.pathname + url.search;
}

export class Flipbook {
  /** `onPick(frame)`: a frame chosen in the strip (or by Enter in the player). */
  constructor({ job, onPick }) {
    this.jobId = job.id;
    this.onPick = onPick;
    this.size = Math.max(16, Math.min(512, Math.max(job.width || 256, job.height || 256)));
    this.width = job.width || 4;
    this.height = job.height || 3;
    this.aspect = `${this.width} / ${this.height}`;
    this.frames = []; // finished frames, in frame order
    this.index = 0;
    this.playing = false;
    this.timer = null;
    this.preloaded = new Map();
    this.pinned = false; // the user moved the player: do not follow new frames

    this.img = h("img", {
      class: "player-image",
      alt: "",
      width: job.width,
      height: job.height,
      draggable: "false",
      style: `aspect-ratio: ${this.aspect}`,
    });
    this.empty = h("div", { class: "player-empty", style: `aspect-ratio: ${this.aspect}` }, "No finished frame yet: frames show here as they are written.");
    this.caption = h("figcaption", { class: "player-caption", "aria-live": "off" });
    this.play = h("button", { type: "button", class: "button small", "aria-label": "Play", onclick: () => this.toggle() }, "▶ Play");
    this.slider = h("input", { type: "range", min: 0, max: 0, value: 0, step: 1, class: "scrub", "aria-label": "Frame of the flipbook" });
    this.slider.addEventListener("input", () => this.go(Number(this.slider.value), { user: true }));
    this.strip = h("ol", { class: "strip", "aria-label": "Finished frames" });
    this.picture = h("div", { class: "player-picture" }, this.img, this.empty);
    this.element = h(
      "div",
      { class: "flipbook" },
      h(
        "figure",
        {
          class: "player",
          tabindex: 0,
          role: "group",
          "aria-roledescription": "flipbook",
          "aria-label": `Flipbook of job ${job.id}: arrow keys step, Space plays, Home and End jump`,
        },
        this.picture,
        this.caption,
        h("div", { class: "player-controls" }, this.play, this.slider, h("span", { class: "fps", title: "Playback rate (the API gives no frame rate: the seed's 30 fps)" }, `${FPS} fps`)),
      ),
      this.strip,
    );
    this.element.querySelector("figure").addEventListener("keydown", (e) => this.key(e));
    this.scrubbing = false;
    this.picture.addEventListener("pointerdown", (e) => {
      if (!this.frames.length) return;
      this.scrubbing = true;
      this.picture.setPointerCapture(e.pointerId);
      this.scrubTo(e);
    });
    this.picture.addEventListener("pointermove", (e) => this.scrubbing && this.scrubTo(e));
    this.picture.addEventListener("pointerup", () => (this.scrubbing = false));
    this.picture.addEventListener("pointercancel", () => (this.scrubbing = false));
    this.render();
  }

  /** The job's frames (all states); keeps the finished ones. */
  setFrames(frames) {
    const current = this.frames[this.index];
    const before = this.frames.map((f) => `${f.frame}:${f.generation}`).join(",");
    this.frames = frames.filter((f) => f.done || f.state === "done");
    const after = this.frames.map((f) => `${f.frame}:${f.generation}`).join(",");
    if (before === after) return;
    if (current && !this.pinned && !this.playing) {
      // Follow the newest frame while nobody has touched the player.
      this.index = this.frames.length - 1;
    } else if (current) {
      const i = this.frames.findIndex((f) => f.frame === current.frame);
      this.index = i >= 0 ? i : Math.min(this.index, this.frames.length - 1);
    } else {
      this.index = Math.max(0, this.frames.length - 1);
    }
    this.renderStrip();
    this.render();
  }

  /** Shows frame number `frame` if it is finished (the page's selected frame). */
  showFrame(frame) {
    const i = this.frames.findIndex((f) => f.frame === frame);
    if (i >= 0 && i !== this.index) {
      this.index = i;
      this.pinned = true;
      this.render();
    }
  }

  key(e) {
    if (e.target.tagName === "BUTTON" && (e.key === " " || e.key === "Enter")) return;
    const n = this.frames.length;
    if (!n) return;
    const onSlider = e.target === this.slider;
    switch (e.key) {
      case "ArrowLeft":
      case "ArrowDown":
        if (!onSlider) this.go(this.index - 1, { user: true });
        break;
      case "ArrowRight":
      case "ArrowUp":
        if (!onSlider) this.go(this.index + 1, { user: true });
        break;
      case "Home":
        if (!onSlider) this.go(0, { user: true });
        break;
      case "End":
        if (!onSlider) this.go(n - 1, { user: true });
        break;
      case " ":
        this.toggle();
        break;
      case "Enter":
        this.onPick(this.frames[this.index].frame);
        break;
      default:
        return;
    }
    e.preventDefault();
  }

  scrubTo(e) {
    const box = this.picture.getBoundingClientRect();
    const t = Math.min(1, Math.max(0, (e.clientX - box.left) / Math.max(1, box.width)));
    this.go(Math.round(t * (this.frames.length - 1)), { user: true });
  }

  go(i, { user = false } = {}) {
    const n = this.frames.length;
    if (!n) return;
    if (user) {
      this.pinned = true;
      if (this.playing) this.stop();
    }
    this.index = Math.max(0, Math.min(n - 1, i));
    this.render();
  }

  toggle() {
    if (this.playing) this.stop();
    else this.start();
  }

  start() {
    if (this.frames.length < 2) return;
    this.playing = true;
    this.pinned = true;
    if (this.index >= this.frames.length - 1) this.index = 0;
    for (const f of this.frames.slice(0, 600)) this.preload(f);
    this.render();
    this.schedule();
  }

  stop() {
    this.playing = false;
    clearTimeout(this.timer);
    this.timer = null;
    this.render();
  }

  schedule() {
    const cur = this.frames[this.index];
    const next = this.frames[this.index + 1];
    if (!next) {
      this.stop();
      return;
    }
    // Animation time: the gap in frame numbers at FPS, held at most MAX_HOLD.
    const hold = Math.min(MAX_HOLD, Math.max(1, next.frame - cur.frame) / FPS);
    this.timer = setTimeout(() => {
      if (!this.playing) return;
      const image = this.preloaded.get(thumb(next, this.size));
      if (image && !image.complete) {
        // Wait for the picture rather than show a blank.
        this.timer = setTimeout(() => this.schedule(), 20);
        return;
      }
      this.index += 1;
      this.render();
      this.schedule();
    }, hold * 1000);
  }

  preload(frame) {
    const src = thumb(frame, this.size);
    if (this.preloaded.has(src)) return;
    const image = new Image();
    image.decoding = "async";
    image.src = src;
    this.preloaded.set(src, image);
  }

  render() {
    const n = this.frames.length;
    this.img.hidden = n === 0;
    this.empty.hidden = n > 0;
    this.slider.max = String(Math.max(0, n - 1));
    this.slider.value = String(this.index);
    this.slider.disabled = n === 0;
    this.play.disabled = n < 2;
    this.play.textContent = this.playing ? "❚❚ Pause" : "▶ Play";
    this.play.setAttribute("aria-label", this.playing ? "Pause" : "Play");
    if (!n) {
      replace(this.caption, "No finished frame yet");
      return;
    }
    const f = this.frames[this.index];
    const src = thumb(f, this.size);
    if (this.img.getAttribute("src") !== src) this.img.src = src;
    this.img.alt = `Frame ${f.frame} at ${timeOfDay(f.time)}`;
    this.slider.setAttribute("aria-valuetext", `frame ${f.frame}, ${timeOfDay(f.time)}`);
    replace(
      this.caption,
      h("span", { class: "caption-frame" }, `Frame ${f.frame}`),
      h("span", { class: "caption-time", title: "time of day" }, timeOfDay(f.time)),
      h("span", { class: "caption-count" }, `${this.index + 1} of ${n} finished`),
    );
    for (const li of this.strip.children) {
      const current = Number(li.dataset.frame) === f.frame;
      li.classList.toggle("current", current);
      // Keep the current frame in sight in the strip (sideways only).
      if (current) {
        const left = li.offsetLeft; // .strip is positioned: its offsetParent
        if (left < this.strip.scrollLeft || left + li.offsetWidth > this.strip.scrollLeft + this.strip.clientWidth) {
          this.strip.scrollLeft = left - (this.strip.clientWidth - li.offsetWidth) / 2;
        }
      }
    }
  }

  /** Adds the strip's new frames in place (kept items keep their images). */
  renderStrip() {
    const old = new Map([...this.strip.children].map((li) => [li.dataset.key, li]));
    const items = this.frames.map((f) => {
      const key = `${f.frame}:${f.generation}`;
      const kept = old.get(key);
      if (kept) return kept;
      return h(
        "li",
        { dataset: { frame: f.frame, key } },
        h(
          "button",
          {
            type: "button",
            class: "strip-frame",
            "aria-label": `Frame ${f.frame} at ${timeOfDay(f.time)}`,
            onclick: () => {
              this.go(
                this.frames.findIndex((x) => x.frame === f.frame),
                { user: true },
              );
              this.onPick(f.frame);
            },
          },
          h("img", { src: thumb(f, STRIP), alt: "", loading: "lazy", width: STRIP, height: Math.round((STRIP * this.height) / this.width) }),
          h("span", {}, `${f.frame} · ${timeOfDay(f.time)}`),
        ),
      );
    });
    // Insert or move each item into place, without detaching the others.
    items.forEach((li, i) => {
      if (this.strip.children[i] !== li) this.strip.insertBefore(li, this.strip.children[i] || null);
    });
    while (this.strip.children.length > items.length) this.strip.lastElementChild.remove();
  }

  destroy() {
    this.stop();
    this.preloaded.clear();
  }
}
