/* Search from a site opened from disk (file://), with nothing from the network.
 *
 * A browser will not start a Web Worker from a file:// page, and the
 * theme's search runs in one.  Opened from disk, a Worker here is a hidden
 * frame of the page that runs the worker's script: what the page posts to
 * it reaches the script's "message" listeners, and what the script posts
 * comes back to the page's.  Served over http(s) nothing changes.
 * (The theme's offline plugin would fetch such a shim from a CDN; this one
 * is part of the site.)
 */
(function () {
  "use strict";
  if (location.protocol !== "file:") {
    return;
  }

  function FrameWorker(url) {
    var worker = this;
    var frame = document.createElement("iframe");
    var inside = [];          // the script's "message" listeners
    var pending = [];         // posted before the script had loaded
    var loaded = false;
    this._listeners = [];
    this.onmessage = null;
    this.onerror = null;

    frame.setAttribute("aria-hidden", "true");
    frame.style.display = "none";
    document.body.appendChild(frame);
    var scope = frame.contentWindow;

    function deliver(listeners, data) {
      var event = { data: data, type: "message" };
      listeners.forEach(function (listener) { listener.call(null, event); });
    }

    scope.postMessage = function (data) {
      setTimeout(function () {
        var all = worker._listeners.slice();
        if (worker.onmessage) { all.push(worker.onmessage); }
        deliver(all, data);
      }, 0);
    };
    var addEventListener = scope.addEventListener.bind(scope);
    scope.addEventListener = function (type, listener, options) {
      if (type === "message") { inside.push(listener); }
      else { addEventListener(type, listener, options); }
    };
    scope.importScripts = function () {
      throw new Error("importScripts is not available to a worker opened from disk");
    };

    var script = scope.document.createElement("script");
    script.src = new URL(url, location.href).href;
    script.onload = function () {
      loaded = true;
      pending.splice(0).forEach(function (data) { deliver(inside, data); });
    };
    script.onerror = function (error) {
      if (worker.onerror) { worker.onerror(error); }
    };
    scope.document.head.appendChild(script);

    this.postMessage = function (data) {
      if (loaded) {
        setTimeout(function () { deliver(inside, data); }, 0);
      } else {
        pending.push(data);
      }
    };
    this.terminate = function () { frame.remove(); };
  }

  FrameWorker.prototype.addEventListener = function (type, listener) {
    if (type === "message") { this._listeners.push(listener); }
  };
  FrameWorker.prototype.removeEventListener = function (type, listener) {
    this._listeners = this._listeners.filter(function (l) { return l !== listener; });
  };

  window.Worker = FrameWorker;
})();
