// Sortable tables: click a header of a table.sortable-table to sort its rows by that column.
// A cell's sort key is its data-sort attribute (numbers sort numerically, empty last), else its text.
(function () {
  "use strict";
  function key(cell) {
    var v = cell.getAttribute("data-sort");
    if (v === null) { v = cell.textContent.trim(); }
    if (v === "") { return { empty: true, num: false, v: "" }; }
    var n = Number(v);
    return isNaN(n) ? { empty: false, num: false, v: v.toLowerCase() } : { empty: false, num: true, v: n };
  }
  function compare(a, b) {
    if (a.empty || b.empty) { return a.empty === b.empty ? 0 : (a.empty ? 1 : -1); }
    if (a.num && b.num) { return a.v - b.v; }
    return String(a.v).localeCompare(String(b.v));
  }
  function sortBy(table, th, col) {
    var current = th.getAttribute("aria-sort");
    var dir = current === "descending" ? "ascending" : (current === "ascending" ? "descending" :
              (th.getAttribute("data-first") || "ascending"));
    var heads = table.tHead.rows[0].cells;
    for (var i = 0; i < heads.length; i++) { heads[i].removeAttribute("aria-sort"); }
    th.setAttribute("aria-sort", dir);
    var body = table.tBodies[0];
    var rows = Array.prototype.slice.call(body.rows);
    var sign = dir === "ascending" ? 1 : -1;
    rows = rows.map(function (r, i) { return { r: r, i: i, k: key(r.cells[col]) }; });
    rows.sort(function (x, y) {
      var c = compare(x.k, y.k);
      if (x.k.empty || y.k.empty) { return c || x.i - y.i; }  // empty cells stay last either way
      return sign * c || x.i - y.i;
    });
    rows.forEach(function (x) { body.appendChild(x.r); });
  }
  function init() {
    var tables = document.querySelectorAll("table.sortable-table");
    Array.prototype.forEach.call(tables, function (table) {
      var heads = table.tHead.rows[0].cells;
      Array.prototype.forEach.call(heads, function (th, col) {
        if (th.classList.contains("nosort")) { return; }
        th.classList.add("sortable");
        th.setAttribute("tabindex", "0");
        th.addEventListener("click", function () { sortBy(table, th, col); });
        th.addEventListener("keydown", function (e) {
          if (e.key === "Enter" || e.key === " ") { e.preventDefault(); sortBy(table, th, col); }
        });
      });
    });
  }
  if (document.readyState === "loading") { document.addEventListener("DOMContentLoaded", init); } else { init(); }
})();
