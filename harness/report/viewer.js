// The report's image viewers (harness/report/viewer.py writes their data and markup). Plain JavaScript, no
// network: each viewer's data file is a script beside the page, inserted when the viewer comes into view.
(function () {
  "use strict";
  // Perceptually ordered ramp (inferno's ends and three stops between) for false colour and error maps.
  const RAMP = [[0, 0, 4], [87, 16, 110], [188, 55, 84], [249, 142, 9], [252, 255, 164]];
  const LUMINANCE = [0.2126, 0.7152, 0.0722];
  const DIMMED = 0.25; // brightness kept outside the chosen mask
  const MIN_SCALE = 0.25, MAX_SCALE = 64;
  let halfTable = null;

  function ramp(t) {
    if (!(t > 0)) return RAMP[0];
    if (t >= 1) return RAMP[RAMP.length - 1];
    const x = t * (RAMP.length - 1), i = Math.floor(x), f = x - i, a = RAMP[i], b = RAMP[i + 1];
    return [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2])];
  }

  function halfToFloat(h) {
    const sign = h & 0x8000 ? -1 : 1, exponent = (h >> 10) & 0x1f, fraction = h & 0x3ff;
    if (exponent === 0) return sign * fraction * Math.pow(2, -24);
    if (exponent === 31) return fraction ? NaN : sign * Infinity;
    return sign * (1 + fraction / 1024) * Math.pow(2, exponent - 15);
  }

  function decode(text, dtype) {
    const binary = atob(text), bytes = new Uint8Array(binary.length);
    for (let i = 0; i < binary.length; i++) bytes[i] = binary.charCodeAt(i);
    if (dtype === "float32") return new Float32Array(bytes.buffer);
    if (!halfTable) {
      halfTable = new Float32Array(65536);
      for (let h = 0; h < 65536; h++) halfTable[h] = halfToFloat(h);
    }
    const halves = new Uint16Array(bytes.buffer), values = new Float32Array(halves.length);
    for (let i = 0; i < halves.length; i++) values[i] = halfTable[halves[i]];
    return values;
  }

  function bits(text) {
    const binary = atob(text), bytes = new Uint8Array(binary.length);
    for (let i = 0; i < binary.length; i++) bytes[i] = binary.charCodeAt(i);
    return bytes;
  }

  function srgbEncode(v) {
    return v <= 0.0031308 ? 12.92 * v : 1.055 * Math.pow(v, 1 / 2.4) - 0.055;
  }

  function clamp01(v) {
    return v > 0 ? (v < 1 ? v : 1) : 0;
  }

  function number(v) {
    if (Number.isNaN(v)) return "NaN";
    if (!Number.isFinite(v)) return v > 0 ? "inf" : "-inf";
    return v === 0 ? "0" : v.toPrecision(5);
  }

  class Viewer {
    constructor(root) {
      this.root = root;
      this.key = root.dataset.viewer;
      this.width = Number(root.dataset.width);
      this.height = Number(root.dataset.height);
      this.relFloor = Number(root.dataset.relFloor);
      this.canvas = root.querySelector(".viewer-canvas");
      this.context = this.canvas.getContext("2d");
      this.scaleNote = root.querySelector(".viewer-scale");
      this.readout = root.querySelector(".viewer-readout");
      this.controls = {};
      root.querySelectorAll("[data-control]").forEach((element) => {
        this.controls[element.dataset.control] = element;
      });
      this.fitScale = this.canvas.width / this.width;
      this.fit();
      this.data = null;
    }

    load() {
      if (this.root.dataset.state !== "pending") return;
      this.root.dataset.state = "loading";
      this.scaleNote.textContent = "loading…";
      const script = document.createElement("script");
      script.src = this.root.dataset.src;
      script.onload = () => this.ready(window.harnessViewerData && window.harnessViewerData[this.key]);
      script.onerror = () => {
        this.root.dataset.state = "failed";
        this.scaleNote.textContent = "could not load " + this.root.dataset.src;
      };
      document.body.appendChild(script);
    }

    ready(payload) {
      if (!payload || payload.width !== this.width || payload.height !== this.height) {
        this.root.dataset.state = "failed";
        this.scaleNote.textContent = "the data file does not match this viewer";
        return;
      }
      const layers = {};
      for (const label in payload.layers) layers[label] = decode(payload.layers[label], payload.dtype);
      const aovs = payload.aovs.map((aov) => ({
        name: aov.name, components: aov.components, values: decode(aov.data, payload.dtype),
      }));
      const masks = {};
      for (const name in payload.masks) masks[name] = bits(payload.masks[name]);
      const errors = {};
      for (const label in payload.errors) {
        errors[label] = {};
        for (const kind in payload.errors[label]) errors[label][kind] = decode(payload.errors[label][kind], payload.dtype);
      }
      this.data = { layers: layers, aovs: aovs, masks: masks, errors: errors, labels: Object.keys(layers) };
      this.peak = this.luminancePeak(layers[this.data.labels[0]]);
      this.offscreen = [0, 1].map(() => {
        const canvas = document.createElement("canvas");
        canvas.width = this.width;
        canvas.height = this.height;
        return canvas;
      });
      this.wire();
      this.root.dataset.state = "ready";
      this.update();
    }

    luminancePeak(values) {
      let peak = 0;
      for (let i = 0; i < values.length; i += 3) {
        const l = LUMINANCE[0] * values[i] + LUMINANCE[1] * values[i + 1] + LUMINANCE[2] * values[i + 2];
        if (l > peak && Number.isFinite(l)) peak = l;
      }
      return peak > 0 ? peak : 1;
    }

    wire() {
      const c = this.controls;
      ["a", "b", "mode", "view", "display", "mask"].forEach((name) => c[name].addEventListener("change", () => this.update()));
      c.stops.addEventListener("input", () => this.update());
      c.split.addEventListener("input", () => this.draw());
      c.flip.addEventListener("click", () => this.flip());
      c["zoom-in"].addEventListener("click", () => this.zoom(2, this.canvas.width / 2, this.canvas.height / 2));
      c["zoom-out"].addEventListener("click", () => this.zoom(0.5, this.canvas.width / 2, this.canvas.height / 2));
      c.fit.addEventListener("click", () => { this.fit(); this.draw(); });
      const canvas = this.canvas;
      let drag = null;
      canvas.addEventListener("pointerdown", (event) => {
        drag = { x: event.clientX, y: event.clientY, panX: this.panX, panY: this.panY, moved: false };
        canvas.setPointerCapture(event.pointerId);
      });
      canvas.addEventListener("pointermove", (event) => {
        if (drag) {
          const [dx, dy] = [event.clientX - drag.x, event.clientY - drag.y];
          if (Math.abs(dx) + Math.abs(dy) > 3) drag.moved = true;
          if (drag.moved) {
            const ratio = canvas.width / canvas.getBoundingClientRect().width;
            this.panX = drag.panX + dx * ratio;
            this.panY = drag.panY + dy * ratio;
            this.draw();
          }
        }
      });
      canvas.addEventListener("pointerup", () => {
        if (drag && !drag.moved) this.flip();
        drag = null;
      });
      canvas.addEventListener("mousemove", (event) => this.pointAt(event.clientX, event.clientY));
      canvas.addEventListener("wheel", (event) => {
        event.preventDefault();
        const [x, y] = this.canvasPoint(event.clientX, event.clientY);
        this.zoom(event.deltaY < 0 ? 2 : 0.5, x, y);
      }, { passive: false });
      canvas.addEventListener("keydown", (event) => {
        if (event.key === "f" || event.key === "F" || event.key === " ") this.flip();
        else if (event.key === "+" || event.key === "=") this.zoom(2, canvas.width / 2, canvas.height / 2);
        else if (event.key === "-") this.zoom(0.5, canvas.width / 2, canvas.height / 2);
        else if (event.key === "0") { this.fit(); this.draw(); }
        else return;
        event.preventDefault();
      });
    }

    fit() {
      this.scale = this.fitScale;
      this.panX = 0;
      this.panY = 0;
    }

    zoom(factor, x, y) {
      const scale = Math.min(MAX_SCALE, Math.max(MIN_SCALE, this.scale * factor));
      // Keep the image point under (x, y) where it is.
      this.panX = x - (x - this.panX) * (scale / this.scale);
      this.panY = y - (y - this.panY) * (scale / this.scale);
      this.scale = scale;
      this.draw();
    }

    flip() {
      const mode = this.controls.mode;
      mode.value = mode.value === "a" ? "b" : "a";
      this.update();
    }

    canvasPoint(clientX, clientY) {
      const box = this.canvas.getBoundingClientRect();
      return [(clientX - box.left) * (this.canvas.width / box.width), (clientY - box.top) * (this.canvas.height / box.height)];
    }

    // The image pixel under a canvas point, or null outside the image.
    pixelAt(x, y) {
      const px = Math.floor((x - this.panX) / this.scale), py = Math.floor((y - this.panY) / this.scale);
      return px >= 0 && py >= 0 && px < this.width && py < this.height ? [px, py] : null;
    }

    // The client coordinates of a pixel's centre, and the canvas point there (for tests and tools).
    clientPoint(px, py) {
      const box = this.canvas.getBoundingClientRect(), ratio = box.width / this.canvas.width;
      const x = this.panX + (px + 0.5) * this.scale, y = this.panY + (py + 0.5) * this.scale;
      return { clientX: box.left + x * ratio, clientY: box.top + y * ratio, x: x, y: y };
    }

    // The RGBA the canvas shows at a pixel's centre.
    shown(px, py) {
      const point = this.clientPoint(px, py);
      return Array.from(this.context.getImageData(Math.floor(point.x), Math.floor(point.y), 1, 1).data);
    }

    state() {
      const c = this.controls;
      return {
        a: c.a.value, b: c.b.value, mode: c.mode.value, view: c.view.value, display: c.display.value,
        stops: Number(c.stops.value) || 0, mask: c.mask.value, split: Number(c.split.value),
      };
    }

    // The largest finite sample of a layer: the relative error's floor is a fraction of the reference's.
    peakValue(label) {
      this.peaks = this.peaks || {};
      if (!(label in this.peaks)) {
        let peak = 0;
        for (const v of this.data.layers[label]) if (Number.isFinite(v) && v > peak) peak = v;
        this.peaks[label] = peak;
      }
      return this.peaks[label];
    }

    // B's channel-mean |B - A| ("abs") or |B - A| / max(|A|, floor) ("rel") at pixel i, as harness.metrics.
    pixelError(view, a, b, i, eps) {
      let sum = 0;
      for (let k = 0; k < 3; k++) {
        const d = Math.abs(b[3 * i + k] - a[3 * i + k]);
        sum += view === "rel" ? d / Math.max(Math.abs(a[3 * i + k]), eps) : d;
      }
      return sum / 3;
    }

    // Per-pixel error of B against A for an error view, with its caption; null where it has no map.
    errorValues(state) {
      if (state.view.startsWith("map:")) {
        const maps = this.data.errors[state.b], kind = state.view.slice(4);
        return maps && maps[kind] ? { values: maps[kind], label: kind + " of " + state.b + " against " + this.data.labels[0] } : null;
      }
      const a = this.data.layers[state.a], b = this.data.layers[state.b], eps = this.relFloor * this.peakValue(state.a);
      const values = new Float32Array(this.width * this.height);
      for (let i = 0; i < values.length; i++) values[i] = this.pixelError(state.view, a, b, i, eps);
      const label = state.view === "rel" ? "|B − A| / max(|A|, " + number(eps) + "), channel mean" : "|B − A|, channel mean";
      return { values: values, label: label };
    }

    inMask(mask, i) {
      return !mask || ((mask[i >> 3] >> (i & 7)) & 1) === 1;
    }

    update() {
      if (!this.data) return;
      const state = this.state(), gain = Math.pow(2, state.stops), mask = state.mask ? this.data.masks[state.mask] : null;
      const n = this.width * this.height;
      this.errorView = state.view !== "image";
      if (this.errorView) {
        const error = this.errorValues(state), image = new ImageData(this.width, this.height);
        if (!error) {
          this.scaleNote.textContent = "no " + state.view.slice(4) + " map for " + state.b;
        } else {
          let top = 0, sum = 0, count = 0;
          for (let i = 0; i < n; i++) {
            if (!this.inMask(mask, i) || !Number.isFinite(error.values[i])) continue;
            top = Math.max(top, error.values[i]);
            sum += error.values[i];
            count++;
          }
          const vmax = state.view === "map:flip" ? 1 : top > 0 ? top : 1;
          for (let i = 0; i < n; i++) {
            const colour = ramp(error.values[i] / vmax), dim = this.inMask(mask, i) ? 1 : DIMMED;
            image.data.set([colour[0] * dim, colour[1] * dim, colour[2] * dim, 255], 4 * i);
          }
          const within = state.mask ? " in " + state.mask : "";
          this.legend(error.label + within + ": mean " + number(count ? sum / count : NaN) + ", max " + number(top), vmax);
        }
        this.offscreen[0].getContext("2d").putImageData(image, 0, 0);
      } else {
        [state.a, state.b].forEach((label, index) => {
          this.offscreen[index].getContext("2d").putImageData(this.display(this.data.layers[label], state, gain, mask), 0, 0);
        });
        if (state.display === "false") this.legend("luminance × 2^" + state.stops + " (linear)", this.peak);
        else this.scaleNote.textContent = "display white = linear " + number(1 / gain) + (state.display === "srgb" ? " (sRGB-encoded)" : " (linear, clipped)");
      }
      this.draw();
    }

    display(values, state, gain, mask) {
      const image = new ImageData(this.width, this.height), out = image.data;
      for (let i = 0, n = this.width * this.height; i < n; i++) {
        const dim = this.inMask(mask, i) ? 1 : DIMMED;
        const r = values[3 * i] * gain, g = values[3 * i + 1] * gain, b = values[3 * i + 2] * gain;
        let colour;
        if (state.display === "false") colour = ramp((LUMINANCE[0] * r + LUMINANCE[1] * g + LUMINANCE[2] * b) / this.peak);
        else if (state.display === "linear") colour = [255 * clamp01(r), 255 * clamp01(g), 255 * clamp01(b)];
        else colour = [255 * srgbEncode(clamp01(r)), 255 * srgbEncode(clamp01(g)), 255 * srgbEncode(clamp01(b))];
        out[4 * i] = Math.round(colour[0] * dim);
        out[4 * i + 1] = Math.round(colour[1] * dim);
        out[4 * i + 2] = Math.round(colour[2] * dim);
        out[4 * i + 3] = 255;
      }
      return image;
    }

    legend(text, top) {
      const note = this.scaleNote;
      note.textContent = "";
      const bar = document.createElement("canvas");
      bar.width = 256;
      bar.height = 1;
      const strip = new ImageData(256, 1);
      for (let x = 0; x < 256; x++) {
        const colour = ramp(x / 255);
        strip.data.set([colour[0], colour[1], colour[2], 255], 4 * x);
      }
      bar.getContext("2d").putImageData(strip, 0, 0);
      const ticks = document.createElement("div");
      ticks.className = "ticks";
      [0, top / 2, top].forEach((value) => {
        const tick = document.createElement("span");
        tick.textContent = number(value);
        ticks.appendChild(tick);
      });
      const caption = document.createElement("div");
      caption.textContent = text;
      note.append(bar, ticks, caption);
    }

    draw() {
      if (!this.data) return;
      const context = this.context, canvas = this.canvas;
      context.setTransform(1, 0, 0, 1, 0, 0);
      context.fillStyle = "#202020";
      context.fillRect(0, 0, canvas.width, canvas.height);
      context.imageSmoothingEnabled = false;
      const place = () => context.setTransform(this.scale, 0, 0, this.scale, this.panX, this.panY);
      const mode = this.controls.mode.value;
      place();
      if (this.errorView || mode !== "split") {
        context.drawImage(this.offscreen[!this.errorView && mode === "b" ? 1 : 0], 0, 0);
        return;
      }
      context.drawImage(this.offscreen[0], 0, 0);
      const split = Math.round(Number(this.controls.split.value) * canvas.width);
      context.save();
      context.setTransform(1, 0, 0, 1, 0, 0);
      context.beginPath();
      context.rect(split, 0, canvas.width - split, canvas.height);
      context.clip();
      place();
      context.drawImage(this.offscreen[1], 0, 0);
      context.restore();
      context.setTransform(1, 0, 0, 1, 0, 0);
      context.fillStyle = "#ffffff";
      context.fillRect(split, 0, 1, canvas.height);
    }

    pointAt(clientX, clientY) {
      if (!this.data) return;
      const [x, y] = this.canvasPoint(clientX, clientY), pixel = this.pixelAt(x, y);
      if (pixel) this.read(pixel[0], pixel[1]);
    }

    // Fill the readout with pixel (px, py)'s values: every layer's linear RGB, the errors, AOVs and masks.
    read(px, py) {
      const i = py * this.width + px, state = this.state(), rows = [["pixel", "pixel", px + ", " + py]];
      for (const label of this.data.labels) {
        const v = this.data.layers[label];
        rows.push(["layer:" + label, label, [v[3 * i], v[3 * i + 1], v[3 * i + 2]].map(number).join(" ")]);
      }
      const a = this.data.layers[state.a], b = this.data.layers[state.b], eps = this.relFloor * this.peakValue(state.a);
      for (const view of ["abs", "rel"]) {
        const name = (view === "abs" ? "|B − A|" : "relative") + " (" + state.b + " vs " + state.a + ")";
        rows.push(["error:" + view, name, number(this.pixelError(view, a, b, i, eps))]);
      }
      for (const label in this.data.errors) {
        for (const kind in this.data.errors[label]) rows.push(["map:" + label + ":" + kind, kind + " (" + label + ")", number(this.data.errors[label][kind][i])]);
      }
      for (const aov of this.data.aovs) {
        const c = aov.components.length, values = [];
        for (let k = 0; k < c; k++) values.push(number(aov.values[c * i + k]));
        const name = aov.name + (c > 1 || aov.components[0] ? " (" + aov.components.join(", ") + ")" : "");
        rows.push(["aov:" + aov.name, name, values.join(" ")]);
      }
      const inside = Object.keys(this.data.masks).filter((name) => this.inMask(this.data.masks[name], i));
      rows.push(["masks", "masks", inside.length ? inside.join(", ") : "none"]);
      const body = document.createElement("tbody");
      for (const [id, name, text] of rows) {
        const row = document.createElement("tr"), head = document.createElement("th"), cell = document.createElement("td");
        row.dataset.row = id;
        head.scope = "row";
        head.textContent = name;
        cell.textContent = text;
        row.append(head, cell);
        body.appendChild(row);
      }
      this.readout.replaceChildren(body);
    }
  }

  const viewers = {};
  document.querySelectorAll(".viewer[data-viewer]").forEach((root) => {
    viewers[root.dataset.viewer] = new Viewer(root);
  });
  window.harnessViewers = viewers;
  const observer = new IntersectionObserver((entries) => {
    for (const entry of entries) {
      if (entry.isIntersecting) {
        viewers[entry.target.dataset.viewer].load();
        observer.unobserve(entry.target);
      }
    }
  }, { rootMargin: "200px" });
  Object.values(viewers).forEach((viewer) => observer.observe(viewer.root));
})();
