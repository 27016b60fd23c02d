/* Keep an inline formula on the same line as what must follow it.
 *
 * A browser may break a line right after an inline formula (MathJax renders it as an
 * inline-block), so "$P$." or "$(0, 1]$, and" or "$\pm 700$ N" can start the next line
 * with a lone full stop, comma or unit.  Before MathJax typesets the page, each inline
 * formula that is directly followed by punctuation, or by a space and a unit, is wrapped
 * together with that text in a span that does not wrap.  Nothing else changes.
 */
(function () {
  "use strict";
  var FOLLOW = /^(?:[,.;:!?)\]\u2019\u201d]+|[ \u00a0](?:%|N|cm\/s|cm|mm\/s|mm|m\/s²|s|g)(?![\w\/])[,.;:)]*)/;

  function glue() {
    var maths = document.querySelectorAll("span.math");
    for (var i = 0; i < maths.length; i++) {
      var m = maths[i], t = m.nextSibling;
      if (!t || t.nodeType !== 3 || !m.parentNode) continue;
      var hit = FOLLOW.exec(t.data);
      if (!hit) continue;
      var box = document.createElement("span");
      box.className = "robsat-nowrap";
      box.style.whiteSpace = "nowrap";
      m.parentNode.insertBefore(box, m);
      box.appendChild(m);
      box.appendChild(document.createTextNode(hit[0].replace(" ", "\u00a0")));
      t.data = t.data.slice(hit[0].length);
    }
  }

  if (document.readyState === "loading") {
    document.addEventListener("DOMContentLoaded", glue);
  } else {
    glue();
  }
})();
