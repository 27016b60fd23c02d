/* Keep an inline formula on the same line as the punctuation that touches it.
 *
 * A browser may break a line on either side of an inline formula (MathJax renders it as
 * an inline-block), so "$P$." or "$(0, 1]$, and" or "$\pm 700$ N" can start the next line
 * with a lone full stop, comma or unit, and "($-0.4$)" can leave its bracket behind.  Each
 * inline formula is wrapped, with the opening bracket or quote right before it and the
 * punctuation (or a space and a unit) right after it, in a span that does not wrap.
 * Nothing else changes; MathJax typesets the formula inside the span as before.
 */
(function () {
  "use strict";
  var AFTER = /^(?:[,.;:!?)\]\u2019\u201d]+|[ \u00a0](?:%|N|cm\/s|cm|mm\/s|mm|m\/s²|s|g)(?![\w\/])[,.;:)]*)/;
  var BEFORE = /[(\[\u2018\u201c]+$/;

  function glue() {
    var maths = document.querySelectorAll("span.math");
    for (var i = 0; i < maths.length; i++) {
      var m = maths[i], parent = m.parentNode;
      if (!parent) continue;
      var next = m.nextSibling, prev = m.previousSibling;
      var after = next && next.nodeType === 3 ? AFTER.exec(next.data) : null;
      var before = prev && prev.nodeType === 3 ? BEFORE.exec(prev.data) : null;
      if (!after && !before) continue;
      var box = document.createElement("span");
      box.className = "robsat-nowrap";
      box.style.whiteSpace = "nowrap";
      parent.insertBefore(box, m);
      if (before) {
        prev.data = prev.data.slice(0, prev.data.length - before[0].length);
        box.appendChild(document.createTextNode(before[0]));
      }
      box.appendChild(m);
      if (after) {
        next.data = next.data.slice(after[0].length);
        box.appendChild(document.createTextNode(after[0].replace(" ", "\u00a0")));
      }
    }
  }

  if (document.readyState === "loading") {
    document.addEventListener("DOMContentLoaded", glue);
  } else {
    glue();
  }
})();
