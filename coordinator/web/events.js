// The farm's live events (GET /v1/events, Server-Sent Events) for whichever
// page is showing. Pages load a REST snapshot first and then apply these.
//
// - EventSource reconnects by itself after a dropped connection and sends
//   Last-Event-ID, so the coordinator replays what was missed (also after a
//   restart, or through another replica). When it gives up (an HTTP error
//   answer closes the stream for good) we open a new one with a backoff; a
//   new EventSource has no Last-Event-ID, so the pages are told to resync.
//   So they are when a stream that never had an event id reconnects (it
//   starts again at the log's end), and when the first stream opens: a
//   stream starts at the log's end, so what changed between the page's
//   snapshot and the stream's start is only caught by a snapshot taken
//   after it.
// - A `resync` event (the server could not replay the gap) makes every
//   page reload its snapshot.
// - Tile events come in bursts: events are queued and handed to the
//   subscribers once per animation frame, in one batch.

const TYPES = ["job", "frame", "tile", "worker", "log", "resync"];

export class Events {
  constructor(url = "/v1/events") {
    this.url = url;
    this.source = null;
    this.subscribers = new Set();
    this.statusListeners = new Set();
    this.queue = [];
    this.scheduled = false;
    this.backoff = 1000;
    this.retryTimer = null;
    this.status = "connecting";
    this.needResync = true; // the first stream's open
    this.lastId = null;
    this.checkSession = async () => true;
  }

  /** `fn(batch)`, batch an array of {type, data, id}; returns an unsubscribe. */
  subscribe(fn) {
    this.subscribers.add(fn);
    return () => this.subscribers.delete(fn);
  }

  /** `fn(status)`: "connecting", "live", "reconnecting" or "stopped". */
  onStatus(fn) {
    this.statusListeners.add(fn);
    fn(this.status);
    return () => this.statusListeners.delete(fn);
  }

  start() {
    if (this.source) return;
    this.needResync = true;
    this.lastId = null;
    this.open();
  }

  stop() {
    clearTimeout(this.retryTimer);
    this.retryTimer = null;
    if (this.source) this.source.close();
    this.source = null;
    this.setStatus("stopped");
  }

  open() {
    const source = new EventSource(this.url, { withCredentials: true });
    this.source = source;
    source.addEventListener("open", () => {
      this.backoff = 1000;
      this.setStatus("live");
      if (this.needResync) {
        this.needResync = false;
        this.push({ type: "resync", data: {}, id: null });
      }
    });
    for (const type of TYPES) {
      source.addEventListener(type, (message) => {
        let data = {};
        try {
          data = message.data ? JSON.parse(message.data) : {};
        } catch {
          console.warn(`dusk: an unreadable ${type} event`, message.data);
          return;
        }
        if (message.lastEventId) this.lastId = message.lastEventId;
        this.push({ type, data, id: message.lastEventId || null });
      });
    }
    source.addEventListener("error", () => {
      if (this.source !== source) return;
      if (source.readyState === EventSource.CONNECTING) {
        // The browser reconnects by itself, with Last-Event-ID, if the
        // stream ever had one.
        if (this.lastId === null) this.needResync = true;
        this.setStatus("reconnecting");
        return;
      }
      // Closed for good (an error status or a wrong content type).
      source.close();
      this.source = null;
      this.needResync = true;
      this.setStatus("reconnecting");
      this.retryTimer = setTimeout(() => this.retry(), this.backoff);
      this.backoff = Math.min(this.backoff * 2, 30000);
    });
  }

  async retry() {
    this.retryTimer = null;
    // A stream refused for a lapsed session is not worth retrying: the
    // session check sends the page back to the sign-in form.
    if (await this.checkSession()) this.open();
    else this.stop();
  }

  push(event) {
    this.queue.push(event);
    if (this.scheduled) return;
    this.scheduled = true;
    const flush = () => {
      this.scheduled = false;
      const batch = this.queue;
      this.queue = [];
      for (const fn of [...this.subscribers]) {
        try {
          fn(batch);
        } catch (e) {
          console.error("dusk: a page failed to apply events", e);
        }
      }
    };
    // requestAnimationFrame does not run in a hidden tab: fall back to a timer.
    if (document.hidden) setTimeout(flush, 250);
    else requestAnimationFrame(flush);
  }

  setStatus(status) {
    this.status = status;
    for (const fn of this.statusListeners) fn(status);
  }
}
