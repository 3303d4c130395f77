/* bond report: the live drawing. Reads the run from the JSON in #report-data, then at each
 * frame colours every bond of the SVG (the <g id="bond-ID"> Graphviz writes) by the sign of
 * its power e*f (orange: along its half arrow, tail to head; blue: against), makes it as
 * thick as |e*f| is against the largest of the run, writes each state beside its storage
 * element (<g id="element-ID">), and shows a bond's effort, flow and power on hover.
 * #t=T in the address opens it at the frame nearest t = T. With #selftest the page checks
 * itself and writes one line per check, then "ok" or "FAIL", into <pre id="selftest">
 * (tests/test_report.c reads it). No framework. */
(function () {
    "use strict";
    var errors = [];
    var consoleError = console.error;
    console.error = function () {
        errors.push(Array.prototype.join.call(arguments, " "));
        return consoleError.apply(console, arguments);
    };
    window.addEventListener("error", function (event) {
        errors.push(String(event.message));
    });

    var SVG = "http://www.w3.org/2000/svg";
    var ALONG = "#d35400", AGAINST = "#1f6fb2", IDLE = "#9e9e9e";
    var data, bonds = [], storage = [], frame = 0, playing = null;
    var slider = document.getElementById("slider");
    var timeLabel = document.getElementById("time");
    var energyLabel = document.getElementById("energy");
    var tooltip = document.getElementById("tooltip");
    var hovered = null;

    function value(v) {
        return v === null || v === undefined ? NaN : v;
    }

    function format(v) {
        if (!isFinite(v)) return String(v);
        if (v === 0) return "0";
        var a = Math.abs(v);
        return a >= 1e-3 && a < 1e5 ? v.toPrecision(4).replace(/\.?0+$/, "") : v.toExponential(3);
    }

    function column(name) {
        var c = data.columns.indexOf(name);
        return c < 0 ? null : data.data[c];
    }

    function setUp() {
        data = JSON.parse(document.getElementById("report-data").textContent);
        var largest = 0;
        data.bonds.forEach(function (b) {
            var e = data.data[b.effort], f = data.data[b.flow], p = [];
            for (var k = 0; k < data.frames; k++) {
                p.push(value(e[k]) * value(f[k]));
                if (isFinite(p[k])) largest = Math.max(largest, Math.abs(p[k]));
            }
            var g = document.getElementById("bond-" + b.id);
            var bond = {id: b.id, e: e, f: f, p: p, g: g, title: "bond " + b.id + ": " + b.tail +
                        " \u2192 " + b.head};
            if (g) {
                /* our tooltip replaces the SVG's own titles */
                Array.prototype.forEach.call(g.querySelectorAll("title"), function (t) {
                    t.parentNode.removeChild(t);
                });
                Array.prototype.forEach.call(g.querySelectorAll("a"), function (a) {
                    a.removeAttributeNS("http://www.w3.org/1999/xlink", "title");
                });
                g.addEventListener("mouseenter", function () { hovered = bond; showTooltip(); });
                g.addEventListener("mousemove", moveTooltip);
                g.addEventListener("mouseleave", function () {
                    hovered = null;
                    tooltip.hidden = true;
                });
            }
            bonds.push(bond);
        });
        data.largestPower = largest > 0 ? largest : 1;
        data.storage.forEach(function (s) {
            var g = document.getElementById("element-" + s.element);
            if (!g) return;
            var box = g.getBBox();
            var text = document.createElementNS(SVG, "text");
            text.setAttribute("class", "state-value");
            text.setAttribute("text-anchor", "middle");
            text.setAttribute("x", box.x + box.width / 2);
            text.setAttribute("y", box.y + box.height + 11);
            g.appendChild(text);
            /* a composed model's names share the instance prefix: the state is shown
             * without it (controller.xt beside controller.Ct reads xt) */
            var dot = s.element.lastIndexOf(".");
            var prefix = dot >= 0 ? s.element.slice(0, dot + 1) : "";
            var name = prefix && s.state.indexOf(prefix) === 0 ? s.state.slice(prefix.length)
                                                               : s.state;
            storage.push({state: name, values: data.data[s.column], text: text});
        });
        data.H = column("H");
        data.E_err = column("E_err");
        slider.max = Math.max(0, data.frames - 1);
        slider.addEventListener("input", function () { show(Number(slider.value)); });
        document.getElementById("play").addEventListener("click", togglePlay);
    }

    function paint(bond, k) {
        if (!bond.g) return;
        var p = bond.p[k];
        var colour = !isFinite(p) || p === 0 ? IDLE : p > 0 ? ALONG : AGAINST;
        var width = isFinite(p) ? 0.8 + 5 * Math.abs(p) / data.largestPower : 0.8;
        bond.g.setAttribute("data-power", String(p));
        bond.g.setAttribute("data-effort", String(value(bond.e[k])));
        bond.g.setAttribute("data-flow", String(value(bond.f[k])));
        Array.prototype.forEach.call(bond.g.querySelectorAll("path, polyline"), function (el) {
            el.setAttribute("stroke", colour);
            el.setAttribute("stroke-width", String(width));
        });
        Array.prototype.forEach.call(bond.g.querySelectorAll("polygon"), function (el) {
            el.setAttribute("stroke", colour);
            el.setAttribute("fill", colour);
        });
    }

    function show(k) {
        frame = Math.max(0, Math.min(data.frames - 1, k));
        slider.value = String(frame);
        bonds.forEach(function (bond) { paint(bond, frame); });
        storage.forEach(function (s) {
            s.text.textContent = s.state + " = " + format(value(s.values[frame]));
        });
        timeLabel.textContent = "t = " + format(value(data.data[0][frame]));
        if (data.H && data.E_err)
            energyLabel.textContent = "H = " + format(value(data.H[frame])) + "   E_err = " +
                                      format(value(data.E_err[frame]));
        if (hovered) showTooltip();
    }

    function showTooltip() {
        var b = hovered, k = frame;
        tooltip.textContent = b.title + "\ne = " + format(value(b.e[k])) + "\nf = " +
                              format(value(b.f[k])) + "\nP = e\u00b7f = " + format(b.p[k]);
        tooltip.hidden = false;
    }

    function moveTooltip(event) {
        tooltip.style.left = event.clientX + 14 + "px";
        tooltip.style.top = event.clientY + 14 + "px";
    }

    /* a whole run in about ten seconds, whatever its number of frames */
    function togglePlay() {
        var button = document.getElementById("play");
        if (playing !== null) {
            cancelAnimationFrame(playing);
            playing = null;
            button.textContent = "Play";
            return;
        }
        if (frame >= data.frames - 1) show(0);
        var start = null, from = frame;
        button.textContent = "Pause";
        function step(now) {
            if (start === null) start = now;
            var k = from + Math.floor((now - start) * data.frames / 10000);
            show(k);
            if (k >= data.frames - 1) {
                playing = null;
                button.textContent = "Play";
                return;
            }
            playing = requestAnimationFrame(step);
        }
        playing = requestAnimationFrame(step);
    }

    /* ---- #selftest ---- */

    function selfTest() {
        var lines = [], failed = false;
        function check(ok, text) {
            lines.push((ok ? "ok   " : "FAIL ") + text);
            if (!ok) failed = true;
        }
        function powers() {
            return bonds.map(function (b) { return b.g ? b.g.getAttribute("data-power") : null; });
        }
        function allNumeric(list) {
            return list.length > 0 && list.every(function (p) {
                return p !== null && isFinite(parseFloat(p));
            });
        }
        check(data.frames > 0, "frames: " + data.frames);
        var missing = bonds.filter(function (b) { return !b.g; }).map(function (b) { return b.id; });
        check(bonds.length > 0 && missing.length === 0,
              "bonds in the drawing: " + (bonds.length - missing.length) + " of " + bonds.length +
              (missing.length ? " (missing: " + missing.join(", ") + ")" : ""));
        show(0);
        var first = powers();
        check(allNumeric(first), "every bond has a power at frame 0");
        slider.value = String(data.frames - 1);
        slider.dispatchEvent(new Event("input"));
        var last = powers();
        check(frame === data.frames - 1, "the slider moved to the last frame (" + frame + ")");
        check(allNumeric(last), "every bond has a power at the last frame");
        var changed = first.filter(function (p, i) { return p !== last[i]; }).length;
        check(changed > 0, "the slider changed the power of " + changed + " bonds");
        var labelled = storage.filter(function (s) {
            return /= -?[0-9]/.test(s.text.textContent) || /= (NaN|-?Infinity)/.test(s.text.textContent);
        }).length;
        check(labelled === storage.length, "states shown beside " + labelled + " of " +
              storage.length + " storage elements");
        var hoverable = bonds.filter(function (b) { return b.g; })[0];
        if (hoverable) {
            hoverable.g.dispatchEvent(new MouseEvent("mouseenter"));
            var shown = !tooltip.hidden && /e = .*\nf = .*\nP = /.test(tooltip.textContent);
            hoverable.g.dispatchEvent(new MouseEvent("mouseleave"));
            check(shown && tooltip.hidden, "hovering bond " + hoverable.id +
                  " shows its effort, flow and power");
        }
        check(errors.length === 0, "no errors" + (errors.length ? ": " + errors.join("; ") : ""));
        lines.push(failed ? "FAIL" : "ok");
        var out = document.getElementById("selftest");
        out.textContent = lines.join("\n");
        out.hidden = false;
    }

    /* #t=5: opens at the frame nearest t = 5 */
    function startFrame() {
        var match = /^#t=(.+)$/.exec(location.hash);
        var t = match ? parseFloat(match[1]) : NaN, best = 0;
        if (!isFinite(t)) return 0;
        for (var k = 0; k < data.frames; k++)
            if (Math.abs(value(data.data[0][k]) - t) < Math.abs(value(data.data[0][best]) - t))
                best = k;
        return best;
    }

    try {
        setUp();
        show(startFrame());
    } catch (e) {
        errors.push("report.js: " + e);
    }
    if (location.hash === "#selftest") {
        try {
            selfTest();
        } catch (e) {
            var out = document.getElementById("selftest");
            out.textContent = "FAIL selftest: " + e + "\nFAIL";
            out.hidden = false;
        }
    }
})();
