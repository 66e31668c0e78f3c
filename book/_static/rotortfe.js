/* rotortfe book: tables as labelled cards on a phone.
 *
 * A table of three or four text columns (the nomenclature, the equation index) did not fit a
 * 390 px phone: its last column, the one that explains, was off-screen behind an overlay
 * scroll bar.  Each body cell gets its column's heading as data-label, and rotortfe.css
 * shows, below 768 px, every row as a card of labelled lines.  Without JavaScript the tables
 * stay as they are (scrollable).
 */
document.addEventListener("DOMContentLoaded", function () {
  document.querySelectorAll("article table").forEach(function (table) {
    var heads = Array.prototype.map.call(table.querySelectorAll("thead th"), function (th) {
      return th.textContent.trim();
    });
    if (heads.length < 2) return;
    table.classList.add("rotortfe-cards");
    table.querySelectorAll("tbody tr").forEach(function (row) {
      Array.prototype.forEach.call(row.children, function (cell, i) {
        if (heads[i]) cell.setAttribute("data-label", heads[i]);
      });
    });
  });
});
