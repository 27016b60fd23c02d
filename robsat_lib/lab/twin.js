/* The kernel-free twin's slider script (robsat_lib.lab.twin.twin_html fills it in with Python's
   percent-formatting: id, data, fig, src; this comment is dropped). It decodes the packed int16
   traces, swaps them into the plotly figure when a slider moves (θ_e, μ_a, LMIs, plant) and
   writes the title as robsat_lib.lab.twin._title does, flagging a plant outside the design box. */

(function () {
  var id = %(id)s, data = %(data)s, L = data.labels;
  function dec(pair) {
    var bin = atob(pair[0]), n = bin.length / 2, out = new Array(n), s = pair[1];
    for (var k = 0; k < n; k++) {
      var v = bin.charCodeAt(2 * k) | (bin.charCodeAt(2 * k + 1) << 8);
      if (v >= 32768) v -= 65536;
      out[k] = v * s;
    }
    return out;
  }
  function title(i, j, l, c, p) {
    var d = L.designs[i][l][j];
    var text = 'design |θᵢ| ≤ ' + L.te[i] + ', μₐ = ' + L.mu[j] + ' (' + L.shape + '), ' + L.lmis[l] +
      '; plant: ' + L.cases[c];
    var flag = L.outside[i][c];
    if (flag) text += "<br><span style='color:#b42318'><b>⚠ " + flag + '</b></span>';
    if (d[0] !== 'certified' || !p) return text + '<br>' + d[0].toUpperCase() + ': no controller (traces: no control, LQR)';
    return text + '<br>CERTIFIED, δₘₐₓ = ' + d[1] + ', gain ‖δₘₐₓ·BᵀP₀‖ = ' + d[2] +
      '<br>robust saturation peaks: d₁ ' + p.peaks[0] + ' cm, ẍₐ₃ ' + p.peaks[1] + ' m/s², |u| ' + p.peaks[2] + ' N';
  }
  function wire(gd) {
    var idx = {te: data.i0, mu: data.j0, lm: data.l0, th: data.c0};
    gd.on('plotly_sliderchange', function (e) {
      var kv = String(e.step.value).split(':');
      idx[kv[0]] = parseInt(kv[1], 10);
      var b = data.base[idx.th], g = data.law[idx.te][idx.lm][idx.mu];
      var p = g < 0 ? null : data.prop[idx.te][idx.lm][g][idx.th];
      var empty = [];
      var ys = [dec(b.drift1), dec(b.lqr.drift1), p ? dec(p.drift1) : empty,
                dec(b.acc3), dec(b.lqr.acc3), p ? dec(p.acc3) : empty,
                dec(b.lqr.force), p ? dec(p.force) : empty];
      Plotly.restyle(gd, {y: ys}, [0, 1, 2, 3, 4, 5, 6, 7]);
      Plotly.relayout(gd, {'title.text': title(idx.te, idx.mu, idx.lm, idx.th, p)});
      gd.setAttribute('data-twin-state', [idx.te, idx.mu, idx.lm, idx.th].join(','));
      gd.setAttribute('data-twin-outside', L.outside[idx.te][idx.th] ? '1' : '0');
    });
    gd.setAttribute('data-twin-outside', L.outside[data.i0][data.c0] ? '1' : '0');
    gd.setAttribute('data-twin-ready', '1');
  }
  function draw() {
    var fig = %(fig)s;
    Plotly.newPlot(id, fig.data, fig.layout, {responsive: true, displaylogo: false}).then(wire);
  }
  if (window.Plotly) { draw(); return; }
  var s = document.createElement('script');
  s.src = %(src)s;
  s.onload = draw;
  s.onerror = function () {
    document.getElementById(id).innerHTML = '<p><i>plotly.js was not found at ' + s.src +
      ': this figure is meant for the rendered book (run the live lab above in a kernel).</i></p>';
  };
  document.head.appendChild(s);
})();
